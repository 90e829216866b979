"""The HTML toolkit of the reports: a page, a table, an embedded image, numbers as text, JSON.

Pages are self-contained: every figure is embedded in ``index.html`` as a base64 PNG (a copy
of each PNG is kept beside it, named in the image's ``data-file``), and ``report.json`` holds
every number plotted (NaN written as null). A page is rendered from the jinja2 template
``templates/page.html.j2`` (autoescaped: text is escaped, only the tables and images built
here go in as HTML). Figures are drawn with matplotlib on the Agg backend (:func:`mpl`), so
no display is needed.
"""

from __future__ import annotations

import base64
import functools
import html
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

from plaiting.jsonsafe import json_safe


def mpl():
    """matplotlib.pyplot on the Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path: Path, dpi: int = 110, tight: bool = True) -> None:
    """Write ``fig`` as a PNG to ``path`` (laid out tight first) and free it."""
    if tight:
        fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    mpl().close(fig)


def fmt(v, digits: int = 3, unit: str = "") -> str:
    """A number for text: None / NaN as 'n/a'."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    if isinstance(v, int | float) and not isinstance(v, bool):
        s = f"{v:.{digits}g}"
    else:
        s = str(v)
    return s + (f" {unit}" if unit else "")


def no_data(ax, reason: str) -> None:
    ax.text(0.5, 0.5, "no data:\n" + reason, ha="center", va="center", transform=ax.transAxes,
            fontsize=9, wrap=True, color="0.3")


def not_measured(why: str) -> str:
    """'not measured (why)': what a page says of a number the run does not have; ``why`` may
    already start with 'not measured: ' (an analyser's reason)."""
    why = why.removeprefix("not measured: ").rstrip(".")
    why = re.sub(r"\s*\(([^()]*)\)", r", \1", why)  # no brackets inside the brackets
    return f"not measured ({why})"


def table_html(header: list[str], rows: list[list]) -> str:
    th = "".join(f"<th>{html.escape(str(h))}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>"
                   for r in rows)
    return f"<table><tr>{th}</tr>{body}</table>"


@dataclass(frozen=True)
class Section:
    """One heading of a page: a caption (text), an embedded figure, HTML below it."""

    heading: str
    caption: str = ""
    image: Path | None = None
    alt: str = ""
    html: str = ""


@functools.cache
def _template():
    import jinja2

    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(Path(__file__).with_name("templates")),
        autoescape=True, trim_blocks=True, lstrip_blocks=True,
        undefined=jinja2.StrictUndefined)
    return env.get_template("page.html.j2")


def _b64(path: Path) -> str:
    return base64.b64encode(Path(path).read_bytes()).decode("ascii")


def page_html(title: str, summary: list[str], sections: list, notes: list[str] = (), *,
              header: list[tuple[str, str]] = (), definitions: list[tuple[str, str]] = (),
              fill_note: str | None = None) -> str:
    """A whole page: title, a header table (label, value), an up-front note, summary lines,
    notes, a definitions box, then sections (:class:`Section`, or (heading, html body))."""
    from plaiting.provenance import jbox_version

    secs = []
    for s in sections:
        if not isinstance(s, Section):
            s = Section(s[0], html=s[1])
        secs.append({"heading": s.heading, "caption": s.caption, "alt": s.alt,
                     "image": _b64(s.image) if s.image is not None else None,
                     "file": Path(s.image).name if s.image is not None else "",
                     "html": s.html})
    return _template().render(title=title, header=list(header), fill_note=fill_note,
                              summary=list(summary), notes=list(notes),
                              definitions=list(definitions), sections=secs,
                              made_by=f"jbox {jbox_version()}")


def img(path: Path, alt: str) -> str:
    """The PNG at ``path`` embedded as an <img> (its file name kept in data-file)."""
    p = Path(path)
    return (f"<img src='data:image/png;base64,{_b64(p)}' data-file='{html.escape(p.name)}' "
            f"alt='{html.escape(alt)}'>")


def write_json(path: Path, obj) -> None:
    """Write ``obj`` as strict JSON (numpy values as numbers, NaN as null)."""
    path.write_text(json.dumps(json_safe(obj), indent=1))
