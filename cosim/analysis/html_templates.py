"""The HTML of the reports, rendered from the Jinja2 templates in ``templates/``.

``render(template_name, **context)`` renders one template of this package
(``cosim.analysis``, folder ``templates``) with autoescape and ``StrictUndefined``
(a name the template uses and the context lacks is an error, not an empty
string). Every report extends ``templates/base.html.j2``: the page's head, its
CSS, a ``title`` and a ``body`` block.
"""

from __future__ import annotations

import functools

from jinja2 import Environment, PackageLoader, StrictUndefined, select_autoescape


@functools.cache
def environment() -> Environment:
    """The one environment of the report templates (it caches the compiled templates)."""
    return Environment(loader=PackageLoader("cosim.analysis", "templates"),
                       autoescape=select_autoescape(["j2", "html"]), undefined=StrictUndefined,
                       trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True)


def render(template_name: str, **context) -> str:
    """The page of ``templates/<template_name>`` for ``context``."""
    return environment().get_template(template_name).render(**context)
