"""rumoca in a child process: a compiler crash becomes an error message, not a dead build.

Protocol: the parent writes ``{"model": NAME, "text": SOURCE, "filename": UNIT}``
as JSON to stdin; the worker prints one JSON object on stdout:

* ``{"ok": true, "files": {path: content}, "dae": {...}}``;
* ``{"ok": false, "syntax": [message, ...]}`` for syntax diagnostics;
* ``{"ok": false, "error": message}`` for any other compiler error.

A crash (signal) shows as the child's return code; the parent reports it.
"""

from __future__ import annotations

import json
import sys

import rumoca


def compile_request(request: dict) -> dict:
    model, text, filename = request["model"], request["text"], request["filename"]
    syntax = [d.message for d in rumoca.validate_source(text, model=model, filename=filename)
              if d.level == "error"]
    if syntax:
        return {"ok": False, "syntax": syntax}
    try:
        compiled = rumoca.Session(roots=[]).loads(text, model=model, filename=filename)
        files = {f.path: f.content for f in compiled.codegen("fmi2").files}
        return {"ok": True, "files": files, "dae": compiled.to_dict()}
    except Exception as err:  # rumoca raises RumocaError and, for some constructs, RuntimeError
        return {"ok": False, "error": str(err) or type(err).__name__}


def main() -> int:
    json.dump(compile_request(json.load(sys.stdin)), sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main())
