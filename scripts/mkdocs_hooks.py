"""mkdocs hook of the API reference: the docstrings use Sphinx's inline roles (``:func:`name```), which
Markdown shows as text; this drops the role and keeps the name as code."""

import re

_ROLE = re.compile(r":(?:py:)?(?:func|class|meth|mod|attr|data|exc|obj|const):(?=<code>)")


def on_page_content(html, page, config, files):
    return _ROLE.sub("", html)
