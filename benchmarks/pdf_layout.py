"""Benchmark: the package's own PDF typesetter (``reports/pdf.py``) against reportlab's platypus.

Issue 21 asks to keep the one that gives the same pages with less code of ours. Printed,
for the certificate PDF of one spec (default paper-case1) and the campaign PDF of a small
campaign of it, each way:

- lines: our code lines (not blank, comment, docstring or import) that lay out and write
  the PDFs: ``reports/pdf.py`` (split into the typesetter and the code that lets one
  drawing of each figure serve the page, ``figures/<key>.pdf`` and the HTML's SVG) plus
  ``render_campaign_pdf``; against ``benchmarks/pdf_reportlab.py``, the prototype;
- pages: the page count, the section headings on page 1, and text spans that reach past the
  right margin (an overflowing table);
- time: best of ``--repeat`` wall times of ``report.pdf`` alone, of ``report.pdf`` with every
  figure's own PDF and SVG, and of ``campaign.pdf`` (the machine is shared: figures vary);
- determinism: two runs give byte-identical files;
- the HTML: whether the prototype's figure SVGs equal the ones the HTML carries today.

The reportlab column needs ``pip install reportlab svglib`` (not dependencies of the
package); without them only our column is printed. ``--png DIR`` also writes every page at
60 dpi (pymupdf) to look at. Run from the repository root:
``PYTHONPATH=src python benchmarks/pdf_layout.py``.
"""

from __future__ import annotations

import argparse
import ast
import io
import sys
import time
from pathlib import Path

from bearingcert.campaigns import campaign
from bearingcert.campaigns.report import campaign_figures, render_campaign_pdf
from bearingcert.certificate import certify
from bearingcert.model import load_formation
from bearingcert.reports import pdf as ours
from bearingcert.reports.figures import report_figures
from bearingcert.reports.plots import report_style

__all__ = ["code_lines", "page_facts", "main"]

ROOT = Path(__file__).resolve().parents[1]
#: reports/pdf.py's definitions that exist so that one drawing of a figure serves three files.
SHARING = {"_MARKS", "_Copying", "_FigureFile", "_copying", "_alone", "_crop_svg"}


def code_lines(path: Path, names: set[str] | None = None, exclude: set[str] = frozenset()
               ) -> int:
    """Lines of ``path`` that are code: not blank, comment, docstring or import.

    Parameters
    ----------
    path : pathlib.Path
        A Python file.
    names : set of str, optional
        Count only these top-level definitions (all when omitted).
    exclude : set of str
        Top-level definitions left out.

    Returns
    -------
    int
    """
    text = path.read_text(encoding="utf-8")
    tree = ast.parse(text)
    lines = text.splitlines()
    drop: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            drop.update(range(node.lineno, node.end_lineno + 1))
        body = getattr(node, "body", None)
        if isinstance(body, list) and body and isinstance(body[0], ast.Expr) \
                and isinstance(body[0].value, ast.Constant) and isinstance(body[0].value.value, str):
            drop.update(range(body[0].lineno, body[0].end_lineno + 1))
    keep: set[int] = set()
    for node in tree.body:
        name = getattr(node, "name", None)
        if name is None and isinstance(node, (ast.Assign, ast.AnnAssign)):
            target = node.targets[0] if isinstance(node, ast.Assign) else node.target
            name = getattr(target, "id", None)
        if name == "__all__" or name in exclude or (names is not None and name not in names):
            continue
        keep.update(range(node.lineno, node.end_lineno + 1))
    return sum(1 for k in keep - drop
               if lines[k - 1].strip() and not lines[k - 1].strip().startswith("#"))


def page_facts(data: bytes, headings: list[str], png: Path | None, label: str) -> str:
    """Pages, the headings on page 1, spans past the right margin; pages as PNG with ``png``.

    Parameters
    ----------
    data : bytes
        A PDF file.
    headings : list of str
        The section headings to look for on page 1.
    png : pathlib.Path, optional
        Folder for ``<label>-<k>.png`` at 60 dpi.
    label : str
        File name prefix.

    Returns
    -------
    str
    """
    import pymupdf

    doc = pymupdf.open(stream=data)
    first = doc[0].get_text()
    on_first = [h.split(".")[0] for h in headings if h in first]
    over = 0
    for k, page in enumerate(doc, start=1):
        limit = page.rect.width - 0.7 * 72 + 1.0 if page.rect.width > 590 else page.rect.width
        over += sum(1 for b in page.get_text("dict")["blocks"] for ln in b.get("lines", ())
                    for sp in ln["spans"] if sp["text"].strip() and sp["bbox"][2] > limit)
        if png is not None:
            page.get_pixmap(dpi=60).save(str(png / f"{label}-{k}.png"))
    return f"{doc.page_count} pages; headings on page 1: {', '.join(on_first) or '-'}; " \
           f"spans past the margin: {over}"


def _best(fn, repeat: int) -> tuple[float, bytes, bool]:
    outs, times = [], []
    for _ in range(max(repeat, 2)):
        t = time.perf_counter()
        outs.append(fn())
        times.append(time.perf_counter() - t)
    return min(times), outs[0], all(o == outs[0] for o in outs)


def _ours_all(cert, plans) -> bytes:
    """report.pdf, every figure's PDF and the HTML's SVGs, as ``write_report`` makes them."""
    titles = {p.key: f"{cert.name}: {p.title}" for p in plans}
    with report_style(), ours._quiet_fonts():
        pages = ours._layout(cert, plans)
        data, files = ours._save_pdf(cert, pages, titles)
    svgs = [ours._crop_svg(pages.placed[p.key], p.key) for p in plans]
    return data + b"".join(files.values()) + "".join(svgs).encode()


def main(argv: list[str] | None = None) -> None:
    """Print the figures (see the module docstring).

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments.
    """
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default="paper-case1")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--samples", type=int, default=60, help="campaign samples")
    ap.add_argument("--png", type=Path, help="write every page at 60 dpi here")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        import pdf_reportlab as rl
    except ImportError as exc:
        rl = None
        print(f"reportlab prototype not run ({exc}): pip install reportlab svglib")
    if args.png:
        args.png.mkdir(parents=True, exist_ok=True)

    pdf_py = ROOT / "src/bearingcert/reports/pdf.py"
    campaign_py = ROOT / "src/bearingcert/campaigns/report.py"
    typeset = code_lines(pdf_py, exclude=SHARING)
    sharing = code_lines(pdf_py, names=SHARING)
    camp = code_lines(campaign_py, names={"render_campaign_pdf"})
    print(f"our lines: reports/pdf.py typesetter {typeset} + figure sharing {sharing}, "
          f"render_campaign_pdf {camp}: {typeset + sharing + camp}")
    if rl is not None:
        proto = ROOT / "benchmarks/pdf_reportlab.py"
        print(f"reportlab prototype lines: certificate "
              f"{code_lines(proto, exclude={'render_campaign_pdf'})} (figure files "
              f"{code_lines(proto, names={'figure_files'})}), campaign "
              f"{code_lines(proto, names={'render_campaign_pdf'})}: {code_lines(proto)}")

    cert = certify(load_formation(args.spec))
    plans = report_figures(cert)
    from bearingcert.reports.sections import report_sections

    headings = [f"{k}. {s.title}" for k, s in
                enumerate(report_sections(cert, tuple(p.key for p in plans)), start=1)]
    runs = {"ours": (lambda: ours.render_pdf(cert, plans), lambda: _ours_all(cert, plans))}
    if rl is not None:
        def rl_all() -> bytes:
            svgs, pdfs = rl.figure_files(cert, plans)
            return rl.render_pdf(cert, plans) + b"".join(pdfs.values()) \
                + "".join(svgs.values()).encode()

        runs["reportlab"] = (lambda: rl.render_pdf(cert, plans), rl_all)
    for label, (pdf_only, everything) in runs.items():
        t_pdf, data, same = _best(pdf_only, args.repeat)
        t_all, _, same_all = _best(everything, args.repeat)
        print(f"{label} {args.spec}: report.pdf {t_pdf:.2f} s, with the figure files "
              f"{t_all:.2f} s; {len(data)} bytes; byte-identical runs: {same and same_all}; "
              f"{page_facts(data, headings, args.png, f'{label}-{args.spec}')}")
    if rl is not None:
        with report_style(), ours._quiet_fonts():
            pages = ours._layout(cert, plans)
        html_svgs = {p.key: ours._crop_svg(pages.placed[p.key], p.key) for p in plans}
        svgs, _ = rl.figure_files(cert, plans)
        equal = sum(svgs[k] == html_svgs[k] for k in html_svgs)
        print(f"the HTML's figure SVGs (crops of the placed figures) equal to standalone "
              f"renders: {equal} of {len(html_svgs)}")

    result = campaign(args.spec, scheduler="none", samples=args.samples, radii=[0.5, 1.0, 3.0],
                      horizon=10, report=False)
    renders = {"ours": render_campaign_pdf}
    if rl is not None:
        renders["reportlab"] = rl.render_campaign_pdf
    for label, render in renders.items():
        t, data, same = _best(lambda: render(result, campaign_figures(result)), args.repeat)
        print(f"{label} campaign: campaign.pdf {t:.2f} s (figures drawn included); "
              f"{len(data)} bytes; byte-identical runs: {same}; "
              f"{page_facts(data, [], args.png, f'{label}-campaign')}")


if __name__ == "__main__":
    main()
