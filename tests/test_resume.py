"""Resume from a file (issue 17): a map stopped by max_boxes or time_limit, saved, loaded in
a fresh object (and with the system rebuilt from the model), then resumed, ends with the
arrays of the uninterrupted map, for both engines; ``intervalws map --resume FILE`` does it
from the command line. Before the fix, ``iw.resume(Paving.load(f))`` raised "holds no
resumable run state"."""

import numpy as np
import pytest

import intervalws as iw
import intervalws.maps as maps
from intervalws import cli

ARRAYS = ("lower", "upper", "status", "count", "depth", "index")
RHO1 = 14.98                       # the 3-RPR slice of the regions tests
WINDOW = {"rho2": (16.0, 24.0), "rho3": (16.0, 24.0)}


def same(a, b):
    for name in ARRAYS:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    if a.sign_counts is None:
        assert b.sign_counts is None
    else:
        assert np.array_equal(a.sign_counts, b.sign_counts), "sign_counts"
    assert set(a.sheets) == set(b.sheets)
    for k in a.sheets:
        assert np.array_equal(a.sheets[k], b.sheets[k]), k


def reload(p, path, monkeypatch):
    """Save, then load in a fresh object, with the process's cache of systems emptied (the
    system is rebuilt from the model as in a new process)."""
    p.save(path)
    monkeypatch.setattr(maps, "_PROBLEMS", {})
    q = iw.Paving.load(path)
    assert q is not p and q.run_state is not None and q.run_state.problem is None
    return q


@pytest.fixture(scope="module")
def orth_regions():
    return iw.map_workspace("orthoglide", eps=0.4, method="regions")


@pytest.fixture(scope="module")
def orth_sheets():
    return iw.map_workspace("orthoglide", eps=0.4, method="sheets")


def test_regions_max_boxes_saved_loaded_resumed(orth_regions, tmp_path, monkeypatch):
    part = iw.map_workspace("orthoglide", eps=0.4, method="regions", max_boxes=200)
    assert part.run_status == "max_boxes" and part.volume("pending") > 0
    q = reload(part, tmp_path / "part.npz", monkeypatch)
    assert q.run_state.engine == "regions"
    for name in ARRAYS:
        assert np.array_equal(getattr(q, name), getattr(part, name)), name
    done = iw.resume(q)
    assert done.complete and done.run_state is None
    same(done, orth_regions)


def test_sheets_time_limit_then_max_boxes_through_two_files(orth_sheets, tmp_path,
                                                             monkeypatch):
    part = iw.map_workspace("orthoglide", eps=0.4, method="sheets", max_boxes=100)
    assert part.run_status == "max_boxes"
    q = reload(part, tmp_path / "a.npz", monkeypatch)
    assert q.run_state.engine == "sheets"
    # stopped by the time limit on the loaded paving, saved and loaded again
    t = iw.resume(q, time_limit=0.0)
    assert t.run_status == "time_limit" and t.volume("pending") > 0
    r = reload(t, tmp_path / "b.npz", monkeypatch)
    mid = iw.resume(r, max_boxes=150)
    assert not mid.complete
    done = iw.resume(reload(mid, tmp_path / "c.npz", monkeypatch))
    assert done.complete
    same(done, orth_sheets)
    # resuming the same incomplete paving twice gives the same result (no shared state)
    same(iw.resume(q), orth_sheets)


def test_errors_name_what_is_wrong(orth_regions, tmp_path):
    f = tmp_path / "full.npz"
    orth_regions.save(f)
    with pytest.raises(ValueError, match="complete: nothing to resume"):
        iw.resume(iw.Paving.load(f))
    part = iw.map_workspace("orthoglide", eps=0.4, method="regions",
                            max_boxes=100)
    part.save(tmp_path / "p.npz")
    q = iw.Paving.load(tmp_path / "p.npz")
    with pytest.raises(ValueError, match="map of 'orthoglide', not of '3rpr'"):
        iw.resume(q, model="3rpr")
    # another system under the same name (other parameters): refused by the fingerprint
    other = iw.load_model("orthoglide")
    q.run_state.settings["fingerprint"] = "0" * 64
    with pytest.raises(ValueError, match="another system"):
        iw.resume(q, model=other)
    # a loaded paving of a system that is not a model's map needs problem=
    q.meta.pop("kind")
    with pytest.raises(ValueError, match="pass problem="):
        iw.resume(q)
    q.run_state = None
    with pytest.raises(ValueError, match="no resumable run state"):
        iw.resume(q)


def run(capsys, *argv):
    rc = cli.main(list(argv))
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


@pytest.fixture(scope="module")
def rpr_window():
    return iw.map_joint_space("3rpr", eps=0.5, slice={"rho1": RHO1}, box=WINDOW)


MAP_3RPR = ("map", "3rpr", "--space", "joint", "--slice", f"rho1={RHO1}", "--box",
            "rho2=16:24", "rho3=16:24", "--eps", "0.5")


def test_regions_slice_of_the_joint_space(rpr_window, tmp_path, monkeypatch):
    """A slice (fixed joint) and a restricted box: the loaded run rebuilds the system of
    the slice from meta and the model name."""
    part = iw.map_joint_space("3rpr", eps=0.5, slice={"rho1": RHO1}, box=WINDOW,
                              max_boxes=60)
    assert not part.complete
    done = iw.resume(reload(part, tmp_path / "s.npz", monkeypatch), model="3rpr")
    assert done.complete and done.meta["slice"] == rpr_window.meta["slice"]
    same(done, rpr_window)


def test_cli_map_resume(rpr_window, tmp_path, capsys, monkeypatch):
    f = tmp_path / "part.npz"
    rc, out, err = run(capsys, *MAP_3RPR, "--max-boxes", "60", "--save", str(f),
                       "--no-progress")
    assert rc == 0, err
    assert iw.Paving.load(f).run_status == "max_boxes"
    monkeypatch.setattr(maps, "_PROBLEMS", {})
    g = tmp_path / "done.npz"
    rc, out, err = run(capsys, "map", "3rpr", "--resume", str(f), "--save", str(g),
                       "--no-progress")
    assert rc == 0, err
    assert f"paving saved to {g}" in out
    done = iw.Paving.load(g)
    assert done.complete
    same(done, rpr_window)
    # without --save the completed result is written back to the resumed file
    rc, out, err = run(capsys, "map", "3rpr", "--resume", str(f), "--no-progress")
    assert rc == 0, err
    same(iw.Paving.load(f), rpr_window)
    # a file without run state (the run was complete): one line naming the file, exit 2
    rc, out, err = run(capsys, "map", "3rpr", "--resume", str(g), "--no-progress")
    assert rc == 2 and str(g) in err and "complete" in err, err
    assert "Traceback" not in err
    rc, out, err = run(capsys, "map", "3rpr", "--resume", str(tmp_path / "no.npz"))
    assert rc == 2 and "no.npz" in err, err
    # the settings are those of the saved run; the model must be the saved one
    rc, out, err = run(capsys, "map", "3rpr", "--resume", str(g), "--eps", "0.1")
    assert rc == 2 and "--eps" in err, err
    part = iw.map_joint_space("3rpr", eps=0.5, slice={"rho1": RHO1}, box=WINDOW,
                              max_boxes=20)
    part.save(tmp_path / "p.npz")
    rc, out, err = run(capsys, "map", "orthoglide", "--resume", str(tmp_path / "p.npz"))
    assert rc == 2 and "not of 'orthoglide'" in err, err


def test_legs_map_of_a_user_model_resumes_in_another_process(tmp_path):
    """A legs-engine workspace map of a model from the user's own file, stopped by
    max_boxes and saved, resumes in a NEW process with ``resume(p, model=FILE)`` (before the
    fix the run state's kernel was looked up among the built-in models: "unknown model"),
    and gives the arrays of the uninterrupted map."""
    import subprocess
    import sys
    from pathlib import Path
    src = (Path(iw.__file__).resolve().parent.parent / "models" / "orthoglide.toml")
    if not src.exists():
        src = Path(iw.__file__).resolve().parent / "models" / "orthoglide.toml"
    text = src.read_text(encoding="utf-8")
    assert 'name = "orthoglide"' in text
    model_file = tmp_path / "myglide.toml"
    model_file.write_text(text.replace('name = "orthoglide"', 'name = "myglide"'),
                          encoding="utf-8")
    m = iw.load_model(str(model_file))
    part = iw.map_workspace(m, eps=0.25, max_boxes=40)
    assert part.meta["method"] == "legs" and not part.complete
    saved = tmp_path / "part.npz"
    part.save(str(saved))
    out = tmp_path / "done.npz"
    code = ("import sys, intervalws as iw\n"
            "p = iw.Paving.load(sys.argv[1])\n"
            "r = iw.resume(p, model=sys.argv[2])\n"
            "assert r.complete\n"
            "r.save(sys.argv[3])\n")
    run = subprocess.run([sys.executable, "-c", code, str(saved), str(model_file), str(out)],
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    done = iw.Paving.load(str(out))
    full = iw.map_workspace(m, eps=0.25)
    assert full.complete and len(done) == len(full)
    assert np.array_equal(done.lower, full.lower) and np.array_equal(done.upper, full.upper)
    assert np.array_equal(done.count, full.count) and np.array_equal(done.status, full.status)
    # another model's file is refused with the reason
    with pytest.raises(iw.InputError, match="map of 'myglide'"):
        iw.resume(iw.Paving.load(str(saved)), model="orthoglide")
