"""Reports: ``report.md`` and, beside it, a self-contained ``report.html``.

The HTML is the Markdown converted by the ``markdown`` package (its ``tables`` extension:
pipe tables become HTML tables), with every image the report refers to embedded as a
base64 PNG (or inline SVG data) and a small inline style sheet: no file or network
resource is needed to read it.
"""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path

from ..errors import MissingDependencyError

_STYLE = """
body { font-family: system-ui, sans-serif; max-width: 70em; margin: 2em auto; padding: 0 1em; line-height: 1.45; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.92em; }
th, td { border: 1px solid #bbb; padding: 0.25em 0.6em; text-align: left; }
th { background: #eee; }
img { max-width: 100%; border: 1px solid #ddd; }
code { background: #f4f4f4; padding: 0 0.2em; }
"""

_MIME = {".png": "image/png", ".svg": "image/svg+xml", ".jpg": "image/jpeg", ".jpeg": "image/jpeg"}
_IMG_SRC = re.compile(r'(<img\b[^>]*?\bsrc=")([^"]+)(")')


def markdown_to_html(text: str, folder: Path, title: str) -> str:
    """A standalone HTML page of the Markdown ``text``; images named relative to ``folder``
    are embedded (a missing image is left as its name)."""
    try:
        import markdown
    except ImportError:  # pragma: no cover - a declared dependency
        raise MissingDependencyError("markdown", "pip install markdown") from None
    body = markdown.markdown(text, extensions=["tables"], output_format="html")
    folder = Path(folder)

    def embed(match: re.Match) -> str:
        name = html.unescape(match.group(2))
        path = folder / name
        mime = _MIME.get(path.suffix.lower())
        if mime is None or "://" in name or not path.is_file():
            return match.group(0)
        data = base64.b64encode(path.read_bytes()).decode("ascii")
        return f"{match.group(1)}data:{mime};base64,{data}{match.group(3)}"

    body = _IMG_SRC.sub(embed, body)
    return (f"<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            f"<title>{html.escape(title)}</title>\n<style>{_STYLE}</style>\n</head>\n<body>\n{body}\n</body>\n</html>\n")


def write_report(folder: Path, text: str, title: str = "") -> list[Path]:
    """Write ``report.md`` (the Markdown ``text``) and ``report.html`` into ``folder``;
    return both paths. ``title`` defaults to the first heading."""
    folder = Path(folder)
    md = folder / "report.md"
    md.write_text(text if text.endswith("\n") else text + "\n")
    if not title:
        first = next((line for line in text.splitlines() if line.startswith("#")), "softrigid report")
        title = first.lstrip("#").strip()
    page = folder / "report.html"
    page.write_text(markdown_to_html(text, folder, title), encoding="utf-8")
    return [md, page]
