"""Modelica sources of one compilation unit, and the way back to file and line.

rumoca compiles one source string. The build concatenates every ``*.mo`` file
of a source directory (sorted by name) into that string and keeps, for each
file, its offset, so that a compiler position (offset or line in the combined
text) maps back to the file and line a user can open.
"""

from __future__ import annotations

import dataclasses
import hashlib
import re
from pathlib import Path

from .build_error import BuildError

UNIT_NAME = "compilation_unit.mo"
"""File name rumoca sees for the combined source (appears in its messages)."""


@dataclasses.dataclass(frozen=True)
class SourceFile:
    path: Path
    offset: int       # character offset of the file's first character in the unit
    first_line: int   # 1-based line of the file's first line in the unit
    text: str


@dataclasses.dataclass(frozen=True)
class CompilationUnit:
    """The concatenated Modelica sources of one directory."""

    files: tuple[SourceFile, ...]
    text: str

    @classmethod
    def from_directory(cls, directory: Path) -> "CompilationUnit":
        paths = sorted(Path(directory).glob("*.mo"))
        if not paths:
            raise BuildError(f"{directory}: no Modelica (*.mo) files found")
        return cls.from_texts([(p, p.read_text(encoding="utf-8")) for p in paths])

    @classmethod
    def from_texts(cls, texts: list[tuple[Path, str]]) -> "CompilationUnit":
        files, chunks, offset, line = [], [], 0, 1
        for path, text in texts:
            if not text.endswith("\n"):
                text += "\n"
            files.append(SourceFile(path, offset, line, text))
            chunks.append(text)
            offset += len(text)
            line += text.count("\n")
        return cls(tuple(files), "".join(chunks))

    def with_text_replaced(self, edits: list[tuple[int, int, str]]) -> "CompilationUnit":
        """The unit with ``text[start:end]`` replaced per edit (non-overlapping)."""
        by_file: dict[int, list[tuple[int, int, str]]] = {}
        for start, end, new in edits:
            index = self._file_index_at(start)
            base = self.files[index].offset
            by_file.setdefault(index, []).append((start - base, end - base, new))
        texts = []
        for index, source in enumerate(self.files):
            text = source.text
            for start, end, new in sorted(by_file.get(index, []), reverse=True):
                text = text[:start] + new + text[end:]
            texts.append((source.path, text))
        return CompilationUnit.from_texts(texts)

    def _file_index_at(self, offset: int) -> int:
        for index in range(len(self.files) - 1, -1, -1):
            if offset >= self.files[index].offset:
                return index
        return 0

    def location_of_offset(self, offset: int) -> str:
        """``path:line`` of a character offset in the unit."""
        source = self.files[self._file_index_at(offset)]
        line = source.text.count("\n", 0, offset - source.offset) + 1
        return f"{source.path}:{line}"

    def location_of_line(self, unit_line: int, column: int | None = None) -> str:
        """``path:line[:column]`` of a 1-based line of the unit."""
        source = self.files[0]
        for candidate in self.files:
            if candidate.first_line <= unit_line:
                source = candidate
        where = f"{source.path}:{unit_line - source.first_line + 1}"
        return f"{where}:{column}" if column is not None else where

    def location_of_class(self, name: str) -> str:
        """``path:line`` where class ``name`` (its last dotted part) is declared, else the first file."""
        leaf = re.escape(name.split(".")[-1])
        found = re.search(rf"\b(?:model|block|class|package|record|function)\s+{leaf}\b", self.text)
        return self.location_of_offset(found.start()) if found else str(self.files[0].path)

    def digest(self) -> str:
        """SHA-256 over the file names and contents (the build's staleness key)."""
        h = hashlib.sha256()
        for source in self.files:
            h.update(source.path.name.encode())
            h.update(b"\0")
            h.update(source.text.encode())
            h.update(b"\0")
        return h.hexdigest()
