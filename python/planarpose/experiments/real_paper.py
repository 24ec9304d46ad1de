"""``planarpose study paper --data DIR --out DIR``: the section 5 protocols on the third-party
data this project keeps (see DIR/INDEX.md), one study per data set and an index report — the
committed docs/reproduction/real/.

Data sets (each skipped, with the reason, where its files are absent):
- section 5.2, OpenCV's left chessboards: 13 views of a 9x6 board, 25 mm squares (as calibrated),
  the published left_intrinsics.yml;
- section 5.2, Zhang's calibration set: 5 views, his published corners (256 per view, Model.txt
  in inches) and his published intrinsics (skew, two radial terms);
- section 5.1, OpenCV's ArUco photo singlemarkersoriginal.jpg with the image that was printed
  for it, singlemarkerssource.png, as the template (printed size not published: US Letter at
  200 dpi, 279.4 x 215.9 mm, assumed — errors in % and degrees do not depend on it);
- section 5.1, OpenCV's four ChArUco calibration views img_00 ... img_03, the template built
  from img_00 undistorted and rectified onto the board (5x7 squares of 40 mm, 20 mm markers,
  DICT_6X6_250), as the paper built its model image from its first view.
Both ArUco sets use tutorial_camera_charuco.yml, calibrated from img_00 ... img_03 (the tutorial's
other camera file leaves 2 px RMS on singlemarkersoriginal.jpg against 0.64 px; SOURCE.md).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from . import real

LETTER_200DPI_MM = (279.4, 215.9)


def zhang_camera(path):
    """(K, dist) from Zhang's published result: line 1 'a c b u0 v0', line 2 'k1 k2'."""
    nums = [ln.split() for ln in Path(path).read_text().splitlines() if ln.strip()]
    a, c, b, u0, v0 = (float(x) for x in nums[0][:5])
    k1, k2 = (float(x) for x in nums[1][:2])
    return np.array([[a, c, u0], [0.0, b, v0], [0.0, 0.0, 1.0]]), np.array([k1, k2, 0.0, 0.0, 0.0])


def _load_camera(path):
    from planarpose.camera_io import load_camera

    K, dist = load_camera(str(path))
    return np.asarray(K, float), np.asarray(dist if dist is not None else [], float)


def datasets(data: Path):
    """(key, title, section, builder) per data set; a builder returns (views, camera, kind, notes)
    or raises FileNotFoundError naming what is missing."""

    def need(*paths):
        for p in paths:
            if not p.exists():
                raise FileNotFoundError(f"{p} not found")

    def opencv_chessboard():
        d = data / "opencv_samples_chessboard"
        need(d / "left_intrinsics.yml")
        images = sorted(d.glob("left*.jpg"))
        need(*(images or [d / "left01.jpg"]))
        views, skipped = real.chessboard_views(images, "9x6", 25.0)
        return views, _load_camera(d / "left_intrinsics.yml"), "chessboard", skipped, "9x6 inner corners, 25 mm"

    def zhang():
        d = data / "zhang_calibration"
        files = [d / f"data{i}.txt" for i in range(1, 6)]
        need(d / "Model.txt", d / "calibration-result-zhang-withdistortion.txt", *files)
        views = real.point_views(d / "Model.txt", files)
        camera = zhang_camera(d / "calibration-result-zhang-withdistortion.txt")
        return views, camera, "points", [], "16x16 corners of 8x8 squares, inches"

    def singlemarkers():
        from planarpose.apps.media import load_image

        d = data / "opencv_contrib_aruco"
        need(d / "singlemarkerssource.png", d / "singlemarkersoriginal.jpg", d / "tutorial_camera_charuco.yml")
        camera = _load_camera(d / "tutorial_camera_charuco.yml")
        views, skipped = real.template_views(
            load_image(d / "singlemarkerssource.png"), [d / "singlemarkersoriginal.jpg"], camera, LETTER_200DPI_MM
        )
        return (
            views,
            camera,
            "template",
            skipped,
            "template singlemarkerssource.png as printed (279.4 x 215.9 mm assumed)",
        )

    def charuco():
        from planarpose.apps.media import load_image

        d = data / "opencv_contrib_aruco"
        images = [d / f"img_0{i}.jpg" for i in range(4)]
        need(d / "tutorial_camera_charuco.yml", *images)
        camera = _load_camera(d / "tutorial_camera_charuco.yml")
        size = (5 * 40.0, 7 * 40.0)
        template = real.rectified_template(
            load_image(images[0]), camera, size, charuco=(5, 7, 40.0, 20.0, "DICT_6X6_250"), px_per_unit=2.5
        )
        views, skipped = real.template_views(template, images, camera, size)
        return (
            views,
            camera,
            "template",
            skipped,
            "template: img_00 undistorted and rectified onto the 200 x 280 mm board",
        )

    return [
        ("opencv_chessboard", "OpenCV sample chessboards (left camera), section 5.2", "5.2", opencv_chessboard),
        ("zhang", "Zhang's calibration set, section 5.2", "5.2", zhang),
        (
            "aruco_singlemarkers",
            "ArUco single-markers photo against its printed image, section 5.1",
            "5.1",
            singlemarkers,
        ),
        ("charuco", "ChArUco calibration views against the first one rectified, section 5.1", "5.1", charuco),
    ]


def run_paper(data, out, *, max_centres=real.MAX_CENTRES, progress=True) -> int:
    from .report.content import claims_section
    from .report.document import Doc
    from .report.document import fmt_number as f

    data, out = Path(data), Path(out)
    out.mkdir(parents=True, exist_ok=True)
    index = Doc()
    index.h(1, "Section 5 of Collins & Bartoli (IJCV 2014) on real images: every method against the gold standard")
    index.p(
        "Generated by `planarpose study paper --data DATA --out docs/reproduction/real` on the third-party data "
        "described in DATA/INDEX.md (not part of this repository). One study per data set; each runs every method "
        "of the family — RPP-SP and EPnP as the paper ran them (the RPnP toolbox's code) and this project's RPP-SP "
        "converged and EPnP+GN beside them — on subsets of each image's correspondences and measures its error "
        "against GEOMREF on all of them. The paper's own images (its 28 'game cover' photos, its smartphone "
        "checkerboard) are not public; these are the closest public data: see each report for what was assumed. "
        "The simulations are in [the main report](../report.md)."
    )
    summary = []
    for key, title, section, build in datasets(data):
        try:
            views, camera, kind, skipped, what = build()
        except FileNotFoundError as e:
            index.h(2, title)
            index.p(f"**Not run:** {e}.")
            continue
        if not views:
            index.h(2, title)
            index.p("**Not run:** no usable view (" + "; ".join(skipped) + ").")
            continue
        if progress:
            print(f"study {key}: {len(views)} view(s)", file=sys.stderr)
        result = real.run_study(views, camera, kind=kind, max_centres=max_centres, progress=progress)
        setup = f"Section {section} protocol; {what}; {len(views)} view(s): {', '.join(v.source for v in views)}." + (
            f" Windows: radius {', '.join(f'{x:.3g}' for x in result['values'])} (k x 0.0435 of the template width, "
            f"the paper's 5.22 mm steps on its 120 mm surface), around up to {max_centres} inliers per image."
            if kind == "template"
            else " Sub-patterns: every m x m sub-grid of the corners, m = 2 to the grid's size."
        )
        claims = real.write_study(
            out / key,
            result,
            title=title,
            setup=setup,
            skipped=skipped,
            group_unit="(mm)" if kind == "template" else "",
        )
        index.h(2, title)
        index.p(f"[Full report]({key}/report.md). {setup}")
        index.img(f"{key}/errors.png", f"{title}: error against the gold standard per subset size")
        claims_section(index, claims, "Claims of the paper's section " + section + " on this data set:")
        allp = result["all_points"]
        index.p("All correspondences against the gold standard (Table 11 layout), mean over the views:")
        index.table(
            ["Method", "R error (deg)", "t error (%)"],
            [[lab, f(s["rot"]["mean"], 4), f(s["trans"]["mean"], 4)] for lab, s in allp.items()],
        )
        summary += [(key, c) for c in claims]
    (out / "report.md").write_text(index.markdown())
    (out / "report.html").write_text(index.html("planarpose: section 5 on real images"))
    counts = {}
    for _, c in summary:
        counts[c["status"]] = counts.get(c["status"], 0) + 1
    print(f"wrote {out / 'report.md'}; claims: " + ", ".join(f"{v} {k}" for k, v in counts.items()), file=sys.stderr)
    return 0
