"""Report, plotting and export on synthetic pavings (fast: no paving run)."""

import base64
import csv
import io
import json
import re

import numpy as np
import pytest

import intervalws as iw
from intervalws import plotting
from intervalws.export import aspects_to_csv, to_csv, to_obj
from intervalws.report import report, summary


def grid_paving(n=8, variables=("rho2", "rho3"), kind="joint space", model=None):
    """An n x n grid over [0, n]^2: count = 2 * (ring index), with undecided and pending
    boxes and sheets (det A sign 0 on the diagonal)."""
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    lo = np.column_stack([i.ravel(), j.ravel()]).astype(float)
    hi = lo + 1.0
    ring = np.minimum.reduce([i, j, n - 1 - i, n - 1 - j]).ravel()
    status = np.where(ring == 0, iw.OUTSIDE, iw.INSIDE).astype(np.int8)
    count = np.where(ring == 0, 0, 2 * ring).astype(np.int32)
    und = (i.ravel() == 3) & (j.ravel() < 5)
    status[und], count[und] = iw.UNDECIDED, -1
    status[-1], count[-1] = iw.PENDING, -1
    status[10], count[10] = iw.INSIDE, -1                     # at least one, count open
    p = iw.Paving.from_boxes(lo, hi, status=status, variables=list(variables))
    p.count = count
    boxes = np.nonzero(count > 0)[0]
    diag = (i.ravel() == j.ravel())[boxes]
    p.sheets = dict(box=boxes, detA=np.where(diag, 0, 1).astype(np.int8),
                    detB=np.ones(boxes.size, np.int8))
    p.meta = dict(kind=kind, eps=[1.0, 1.0], eps_requested=1.0, elapsed_s=0.25)
    if model:
        p.meta["model"] = model
    return p


def cube_paving(n=6):
    g = np.arange(n, dtype=float) - n / 2
    x, y, z = np.meshgrid(g, g, g, indexing="ij")
    lo = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
    hi = lo + 1.0
    r = np.linalg.norm(lo + 0.5, axis=1)
    status = np.where(r < 2.0, iw.INSIDE, np.where(r < 2.6, iw.UNDECIDED, iw.OUTSIDE))
    p = iw.Paving.from_boxes(lo, hi, status=status.astype(np.int8), variables=["x", "y", "z"])
    p.count = np.where(status == iw.INSIDE, np.where(lo[:, 2] < 0, 1, 2),
                       np.where(status == iw.OUTSIDE, 0, -1)).astype(np.int32)
    inside = np.nonzero(status == iw.INSIDE)[0]
    p.sheets = dict(box=inside, detA=np.where(lo[inside, 0] == 0, 0, 1).astype(np.int8),
                    detB=np.ones(inside.size, np.int8))
    p.meta = dict(kind="workspace", model="orthoglide", parameters={"L": "2"}, eps=0.5,
                  eps_requested=0.5, elapsed_s=1.5)
    return p


def pngs_of(page):
    return [base64.b64decode(b) for b in
            re.findall(r"src='data:image/png;base64,([A-Za-z0-9+/=]+)'", page)]


def assert_not_blank(data):
    from matplotlib.image import imread
    img = imread(io.BytesIO(data), format="png")
    assert img.shape[0] > 100 and img.shape[1] > 100
    assert img[..., :3].std() > 0.05


# -- plotting ---------------------------------------------------------------------------------

def test_plot_paving_by_count_labels_and_legend():
    p = grid_paving()
    artists = plotting.plot_paving(p)
    ax = artists[0].axes
    assert ax.get_xlabel() == "rho2" and ax.get_ylabel() == "rho3"
    colls, legend = artists[:-1], artists[-1]
    labels = [c.get_label() for c in colls]
    assert labels == ["0 solutions", "2 solutions", "4 solutions", "6 solutions",
                      "at least 1 (count undecided)", "undecided", "pending"]
    assert sum(len(c.get_paths()) for c in colls) == len(p)      # every box drawn once
    assert legend.get_title().get_text() == "DKP solutions"
    assert [t.get_text() for t in legend.get_texts()] == labels
    # distinct colours per class
    colors = {tuple(np.round(c.get_facecolor()[0], 3)) for c in colls}
    assert len(colors) == len(colls)
    # legend outside the axes (to the right)
    assert legend.get_bbox_to_anchor().x0 >= ax.get_window_extent().x1 - 1


def test_plot_paving_by_status_and_ax_given():
    from matplotlib.figure import Figure
    fig = Figure()
    ax = fig.add_subplot()
    artists = plotting.plot_paving(grid_paving(), ax=ax, color_by="status", legend=False)
    assert all(a.axes is ax for a in artists)
    assert [a.get_label() for a in artists] == ["inside (certified)", "outside (certified)",
                                               "undecided", "pending"]
    assert ax.get_legend() is None
    with pytest.raises(ValueError, match="color_by"):
        plotting.plot_paving(grid_paving(), color_by="colour")


def test_plot_section_of_3d_paving():
    p = cube_paving()
    artists = plotting.plot_paving(p, section={"z": 0.5})
    ax = artists[0].axes
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("x", "y")
    assert "z = 0.5" in ax.get_title()
    n_drawn = sum(len(a.get_paths()) for a in artists[:-1])
    assert n_drawn == 36                                       # one layer of the 6x6x6 grid
    # a section on a face draws one layer, not two
    assert sum(len(a.get_paths()) for a in plotting.plot_paving(p, section={"z": 0.0})[:-1]) == 36
    a2 = plotting.plot_paving(p, section={"x": 0.2}, coords=["z", "y"])
    assert (a2[0].axes.get_xlabel(), a2[0].axes.get_ylabel()) == ("z", "y")
    with pytest.raises(ValueError, match="section"):
        plotting.plot_paving(p)                                # 3-D needs a section
    with pytest.raises(ValueError, match="outside"):
        plotting.plot_paving(p, section={"z": 99})
    with pytest.raises(ValueError, match="not a coordinate"):
        plotting.plot_paving(p, section={"w": 0})


def test_plot_singular_curve_overlay():
    p = grid_paving()
    arts = plotting.plot_paving(p, legend=False)
    over = plotting.plot_singular_curve(p, ax=arts[0].axes)
    (pc,) = over
    n_diag = int(np.sum((p.sheets["detA"] == 0)))
    assert len(pc.get_paths()) == n_diag
    assert tuple(pc.get_facecolor()[0][:3]) == (0.0, 0.0, 0.0)
    assert pc.get_label() == "det A = 0 possible"
    lg = plotting.add_legend(arts[0].axes, arts + over, "DKP solutions")
    assert "det A = 0 possible" in [t.get_text() for t in lg.get_texts()]
    # on its own axes, labelled
    own = plotting.plot_singular_curve(p, which="detB")
    assert own[0].axes.get_xlabel() == "rho2" and len(own[0].get_paths()) == 0


def test_plot_boxes_3d_outer_faces_and_subsampling():
    p = cube_paving()
    arts = plotting.plot_boxes_3d(p)
    ax = arts[0].axes
    ax.figure.draw_without_rendering()            # 3-D paths exist once projected
    assert ax.name == "3d"
    assert (ax.get_xlabel(), ax.get_ylabel(), ax.get_zlabel()) == ("x", "y", "z")
    polys = sum(len(a.get_paths()) for a in arts[:-1])
    inside = int((p.status == iw.INSIDE).sum())
    assert 0 < polys < 6 * inside                               # shared faces dropped
    # a full 2x2x2 block shows exactly its 24 outer faces
    lo = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], float)
    block = iw.Paving.from_boxes(lo, lo + 1, variables=["a", "b", "c"])
    arts = plotting.plot_boxes_3d(block, color="tab:blue")
    arts[0].axes.figure.draw_without_rendering()
    assert sum(len(a.get_paths()) for a in arts) == 24
    arts = plotting.plot_boxes_3d(p, select="undecided", max_boxes=10, legend=False)
    assert len(arts) >= 1
    with pytest.raises(ValueError, match="3-D"):
        plotting.plot_boxes_3d(grid_paving())


def test_plot_volumes_bars():
    p = grid_paving()
    arts = plotting.plot_volumes(p)
    rows = plotting.volume_rows(p)
    assert sum(r["volume"] for r in rows) == pytest.approx(64.0)
    assert [t.get_text() for t in arts[0].axes.get_yticklabels()] == [r["label"] for r in rows]


# -- report -----------------------------------------------------------------------------------

def test_report_2d_joint_space_slice(tmp_path):
    p = grid_paving(model="3rpr")
    p.meta["slice"] = {"rho1": "749/50"}
    p.meta["parameters"] = summary(p)["parameters"]
    path = report(p, tmp_path / "r")
    assert path.endswith("index.html")
    page = open(path, encoding="utf-8").read()
    pngs = pngs_of(page)
    assert len(pngs) >= 3
    for data in pngs:
        assert_not_blank(data)
    assert "Slice rho1 = 14.98" in page
    assert "det A" in page and "det B" in page and "What certified means" in page
    assert "-rho1**2 + x**2 + y**2 = 0" in page                    # 3rpr's first equation
    s = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert s["model"] == "3rpr" and s["kind"] == "joint space"
    assert s["boxes"] == len(p)
    assert s["counts"] == {"0": 26.0, "2": 18.0, "4": 11.0, "6": 2.0}
    assert s["counts"] == {str(k): v for k, v in p.counts().items()}
    assert s["volumes"]["undecided"] == 5.0 and s["volumes"]["pending"] == 1.0
    assert s["uncounted_volume"] == 7.0
    assert s["model_info"]["name"] == "3rpr"
    assert [f["file"] for f in s["figures"]] == ["fig1_count.png", "fig2_status.png",
                                                 "fig3_detA.png", "fig9_volumes.png"]
    for f in s["figures"]:
        assert (tmp_path / "r" / f["file"]).stat().st_size > 1000


def test_report_3d_workspace(tmp_path):
    p = cube_paving()
    page = open(report(p, tmp_path), encoding="utf-8").read()
    pngs = pngs_of(page)
    assert len(pngs) >= 4
    for data in pngs:
        assert_not_blank(data)
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["model_info"]["det_B"] == "-8*(-rho1 + x)*(-rho2 + y)*(-rho3 + z)"
    assert s["volumes"]["total"] == pytest.approx(216.0)
    assert s["counts"]["1"] + s["counts"]["2"] == pytest.approx(p.volume("inside"))


def test_report_without_model_and_incomplete(tmp_path):
    p = grid_paving(variables=("a", "b"), kind=None)
    p.meta = {}
    p.run_status = "time_limit"
    page = open(report(p, tmp_path), encoding="utf-8").read()
    assert "stopped early" in page
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["model"] is None and s["complete"] is False and s["model_info"] is None
    with pytest.raises(TypeError):
        report({"not": "a paving"}, tmp_path)


# -- export -----------------------------------------------------------------------------------

def test_to_csv_round_trip(tmp_path):
    p = grid_paving()
    p.lower[0, 0] = 1 / 3 - 1                                  # a bound needing 17 digits
    assert to_csv(p, tmp_path / "p.csv") == len(p)
    with open(tmp_path / "p.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == ["rho2_lo", "rho2_hi", "rho3_lo", "rho3_hi", "status", "count"]
    assert float(rows[0]["rho2_lo"]) == p.lower[0, 0]
    assert [int(r["count"]) for r in rows] == p.count.tolist()
    names = {iw.INSIDE: "inside", iw.OUTSIDE: "outside", iw.UNDECIDED: "undecided",
             iw.PENDING: "pending"}
    assert [r["status"] for r in rows] == [names[s] for s in p.status]


def _read_obj(path):
    v, f, g = [], [], []
    for line in open(path):
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "v":
            v.append([float(x) for x in parts[1:]])
        elif parts[0] == "f":
            f.append([int(x) - 1 for x in parts[1:]])
        elif parts[0] == "g":
            g.append(parts[1])
    return np.array(v), f, g


def test_to_obj_cubes_and_quads(tmp_path):
    p = cube_paving()
    n = to_obj(p, tmp_path / "ws.obj")
    assert n == int((p.status == iw.INSIDE).sum())
    v, faces, groups = _read_obj(tmp_path / "ws.obj")
    assert v.shape == (8 * n, 3) and len(faces) == 6 * n
    assert groups == ["count_1", "count_2"]
    # outward normals: every face normal points away from its cube's centre
    for k, face in enumerate(faces[:12]):
        pts = v[face]
        centre = v[8 * (k // 6): 8 * (k // 6) + 8].mean(axis=0)
        normal = np.cross(pts[1] - pts[0], pts[2] - pts[0])
        assert np.dot(normal, pts.mean(axis=0) - centre) > 0
    assert v.min(axis=0).tolist() == p.lower[p.status == iw.INSIDE].min(axis=0).tolist()

    q = grid_paving()
    n2 = to_obj(q, tmp_path / "js.obj", select="all")
    v, faces, groups = _read_obj(tmp_path / "js.obj")
    assert n2 == len(q) and v.shape == (4 * n2, 3) and len(faces) == n2
    assert np.all(v[:, 2] == 0)
    assert "undecided" in groups and "pending" in groups
    mask = q.status == iw.UNDECIDED
    assert to_obj(q, tmp_path / "u.obj", select=mask) == int(mask.sum())
    with pytest.raises(ValueError):
        to_obj(iw.Paving.from_boxes([[0.0]], [[1.0]]), tmp_path / "bad.obj")


def test_aspects_to_csv(tmp_path):
    rows = [{"aspect": 0, "detA": 1, "volume": 2.5, "boxes": np.int64(12)},
            {"aspect": 1, "detA": -1, "mode": (1, -1, 1), "volume": np.float64(0.1)}]
    assert aspects_to_csv(rows, tmp_path / "a.csv") == 2
    with open(tmp_path / "a.csv", newline="") as f:
        got = list(csv.DictReader(f))
    assert list(got[0]) == ["aspect", "detA", "volume", "boxes", "mode"]
    assert got[0]["boxes"] == "12" and got[0]["mode"] == ""
    assert json.loads(got[1]["mode"]) == [1, -1, 1]
    assert float(got[1]["volume"]) == 0.1
    with pytest.raises(ValueError):
        aspects_to_csv([1, 2], tmp_path / "b.csv")
