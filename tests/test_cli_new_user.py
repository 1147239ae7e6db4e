"""What a new user hit on a fresh clone, each case as the user met it: one clear line and a
non-zero exit before any work where the problem can be known before, no data lost, no slow or
noisy failure. The frames are small rendered scenes (160x120), so every case runs in seconds."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from objcomp_replay.cli import main

REPO = Path(__file__).resolve().parents[1]
FAST_MCMC = "300"  # --samples: the belief's size does not matter to these cases


def _one_line(capsys, code: int, expected: int = 2) -> str:
    cap = capsys.readouterr()
    lines = [ln for ln in cap.err.strip().splitlines()  # the once-after-install compile note
             if not ln.startswith("objcomp-replay: preparing the numba kernels")]
    assert code == expected, (code, cap.err, cap.out[-2000:])
    assert len(lines) == 1, cap.err
    assert "Traceback" not in cap.err + cap.out
    return lines[0]


@pytest.fixture(scope="module")
def frame(tmp_path_factory):
    """One rendered clearing-v1 frame as the files a user has: rgb.png, depth.png (16-bit mm)."""
    from objcomp_replay.sim import CameraConfig, SimWorld, load_scene

    with SimWorld(load_scene("clearing-v1", 0), camera=CameraConfig(width=160, height=120),
                  seed=0) as world:
        f = world.render()
    root = tmp_path_factory.mktemp("frame")
    cv2.imwrite(str(root / "rgb.png"), cv2.cvtColor(f.rgb, cv2.COLOR_RGB2BGR))
    cv2.imwrite(str(root / "depth.png"), np.round(f.depth * 1000).astype(np.uint16))
    return {"root": root, "K": f.K}


def _folder(frame, where: Path, *, K=None, depth: np.ndarray | None = None,
            depth_scale: float = 0.001) -> Path:
    """The import-frames layout of the one frame (camera.yaml, rgb/, depth/)."""
    fx, fy, cx, cy = (K if K is not None else
                      (frame["K"][0, 0], frame["K"][1, 1], frame["K"][0, 2], frame["K"][1, 2]))
    for sub in ("rgb", "depth"):
        (where / sub).mkdir(parents=True)
    (where / "rgb" / "000000.png").write_bytes((frame["root"] / "rgb.png").read_bytes())
    if depth is None:
        (where / "depth" / "000000.png").write_bytes((frame["root"] / "depth.png").read_bytes())
    else:
        cv2.imwrite(str(where / "depth" / "000000.png"), depth)
    (where / "camera.yaml").write_text(f"fx: {fx}\nfy: {fy}\ncx: {cx}\ncy: {cy}\n"
                                       f"depth_scale: {depth_scale}\nfps: 2.0\n")
    return where


def _perceive_argv(frame, out: Path, *, fx=None, cx=None, scale=None, depth=None) -> list[str]:
    K = frame["K"]
    argv = ["perceive", "--rgb", str(frame["root"] / "rgb.png"),
            "--depth", str(depth or frame["root"] / "depth.png"),
            "--fx", str(fx or K[0, 0]), "--fy", str(fx or K[1, 1]),
            "--cx", str(K[0, 2] if cx is None else cx), "--cy", str(K[1, 2]), "--png", str(out)]
    return argv + (["--depth-scale", str(scale)] if scale is not None else [])


# ------------------------------------------------------------------ data lost


def test_train_pair_model_needs_out_and_never_replaces_a_shipped_model(capsys):
    from objcomp_replay.perception.config import DEFAULT_PAIR_MODEL

    before = DEFAULT_PAIR_MODEL.read_bytes()
    line = _one_line(capsys, main(["train-pair-model", "--scenes", "2"]))
    assert "--out" in line and "required" in line
    for out in (DEFAULT_PAIR_MODEL, DEFAULT_PAIR_MODEL.with_name("pair_model_real.json")):
        t0 = time.perf_counter()
        line = _one_line(capsys, main(["train-pair-model", "--scenes", "2", "--out", str(out)]))
        assert "shipped model" in line and "--force" in line, line
        assert time.perf_counter() - t0 < 10, "refused only after work"
    assert DEFAULT_PAIR_MODEL.read_bytes() == before


@pytest.mark.parametrize("which", ["import-frames", "import-bag", "import"])
def test_an_existing_recording_is_replaced_only_with_force(which, frame, tmp_path, capsys):
    out = tmp_path / "session.mcap"
    out.write_bytes(b"the recording of a session")
    source = tmp_path / "x.bag" if which == "import-bag" else _folder(frame, tmp_path / "frames")
    argv = [which, str(source), "--out", str(out), "--samples", FAST_MCMC, "--quiet"]
    if which == "import-bag":
        source.write_bytes(b"not even a bag")  # refused before the bag is opened
        argv += ["--rgb", "/c", "--depth", "/d", "--info", "/i"]
    if which == "import":  # the registry's command, here with the built-in folder source
        argv += ["--source", "frames"]
    line = _one_line(capsys, main(argv))
    assert f"--out {out} exists; add --force to replace it" in line
    assert out.read_bytes() == b"the recording of a session"
    rrd = tmp_path / "s.rrd"
    rrd.write_bytes(b"viewer file")
    line = _one_line(capsys, main([*argv[:3], str(tmp_path / "new.mcap"), *argv[4:],
                                   "--rrd", str(rrd)]))
    assert "--rrd" in line and "--force" in line and rrd.read_bytes() == b"viewer file"
    if which != "import-bag":  # with --force the import runs and replaces it
        assert main([*argv, "--force", "--no-table"]) == 0
        from objcomp_replay.replay.reader import EpisodeReader

        assert EpisodeReader(out).n_steps == 1


# ------------------------------------------------------------------ imports check as perceive


@pytest.mark.parametrize("case", ["8-bit depth", "cx outside", "no patch", "depth scale 1"])
def test_imports_refuse_what_perceive_refuses(case, frame, tmp_path, capsys):
    K = (frame["K"][0, 0], frame["K"][1, 1], frame["K"][0, 2], frame["K"][1, 2])
    depth, scale = None, 0.001
    if case == "8-bit depth":
        depth = np.full((120, 160), 200, np.uint8)
    elif case == "cx outside":
        K = (K[0], K[1], 319.5, K[3])  # intrinsics of a 640-wide camera
    elif case == "no patch":
        K = (K[0] * 100, K[1] * 100, K[2], K[3])
    else:
        scale = 1.0
    folder = _folder(frame, tmp_path / "f", K=K, depth=depth, depth_scale=scale)
    out = tmp_path / "o.mcap"
    line = _one_line(capsys, main(["import-frames", str(folder), "--out", str(out), "--quiet",
                                   "--samples", FAST_MCMC]))
    says = {"8-bit depth": "8-bit", "cx outside": "cx 319.5 lies outside the 160x120",
            "no patch": "finds no patch", "depth scale 1": "is the depth scale right"}[case]
    assert says in line, line
    assert "Error" not in line  # no exception class names
    assert not out.exists() and not list(tmp_path.glob("o.mcap*"))
    # perceive says the same about the same frame
    png = tmp_path / "p.png"
    if case == "8-bit depth":
        cv2.imwrite(str(tmp_path / "d8.png"), depth)
        argv = _perceive_argv(frame, png, depth=tmp_path / "d8.png")
    else:
        argv = _perceive_argv(frame, png, fx=K[0] if case == "no patch" else None,
                              cx=K[2], scale=scale if case == "depth scale 1" else None)
    line = _one_line(capsys, main(argv))
    assert {"8-bit depth": "8-bit", "cx outside": "--cx 319.5 lies outside the 160x120",
            "no patch": "finds no patch", "depth scale 1": "is the depth scale right"}[case] in line
    assert not png.exists()


def test_perceive_with_intrinsics_that_find_no_patch_is_one_line(frame, tmp_path, capsys):
    png = tmp_path / "p.png"
    line = _one_line(capsys, main(_perceive_argv(frame, png, fx=frame["K"][0, 0] * 100)))
    assert "finds no patch" in line and "--fx" in line and "zero-size" not in line
    assert main(_perceive_argv(frame, png)) == 0  # the same frame with its intrinsics works
    assert png.is_file()


def test_perceive_depth_scale_says_the_readings_are_out_of_range(frame, tmp_path, capsys):
    line = _one_line(capsys, main(_perceive_argv(frame, tmp_path / "p.png", scale=1)))
    assert "only 0 depth pixel(s) in range 0.1..4 m" in line
    assert "reading(s) outside it (0 nearer," in line and "is the depth scale right" in line


# ------------------------------------------------------------------ slow or noisy failures


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_an_unreachable_ray_address_is_one_line_within_seconds(tmp_path, capsys):
    pytest.importorskip("ray")
    import ray

    if ray.is_initialized():  # a Ray test left its instance running: the address is not used
        pytest.skip("Ray is already initialised in this process")
    port = _closed_port()
    t0 = time.perf_counter()
    line = _one_line(capsys, main(["simulate", "--task", "search", "--method", "pomdp",
                                   "--out", str(tmp_path / "o"), "--backend", "ray",
                                   "--ray-address", f"127.0.0.1:{port}", "--quiet"]))
    assert time.perf_counter() - t0 < 8
    assert f"nothing answers at 127.0.0.1:{port}" in line and "connection refused" in line
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


def test_ray_addresses_name_their_head():
    from objcomp_replay.errors import InputError
    from objcomp_replay.execution.ray_backend import head_endpoint

    assert head_endpoint("auto") is None
    assert head_endpoint("10.0.0.5:6380") == ("10.0.0.5", 6380)
    assert head_endpoint("ray://head:10001") == ("head", 10001)
    assert head_endpoint("ray://head") == ("head", 10001)
    assert head_endpoint("head") == ("head", 6379)
    with pytest.raises(InputError):
        head_endpoint("head:port")


def test_viewer_without_a_display_is_one_line_at_once(tmp_path, capsys, monkeypatch):
    from recorders import rerun_live

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    port = _closed_port()  # no viewer runs there
    monkeypatch.setattr(rerun_live.spawn_viewer, "__defaults__", (port, 20.0))
    t0 = time.perf_counter()
    line = _one_line(capsys, main(["simulate", "--task", "search", "--method", "pomdp",
                                   "--out", str(tmp_path / "o"), "--viewer", "--quiet"]))
    assert time.perf_counter() - t0 < 5
    assert "no display" in line and "--connect" in line
    assert not (tmp_path / "o").exists()
    assert rerun_live.has_display({"DISPLAY": ":0"}) and not rerun_live.has_display({}) \
        or sys.platform == "darwin"


MISSING_LIBUSB = '''
import sys
class _NoLibusb:
    """Makes `import open3d` fail as it does on a machine without libusb."""
    def find_spec(self, name, path=None, target=None):
        if name == "open3d" or name.startswith("open3d."):
            raise OSError("libusb-1.0.so.0: cannot open shared object file: No such file or directory")
        return None
sys.meta_path.insert(0, _NoLibusb())
'''


@pytest.mark.slow
def test_a_missing_system_library_is_one_line_before_any_work(tmp_path):
    site = tmp_path / "site"
    site.mkdir()
    (site / "sitecustomize.py").write_text(MISSING_LIBUSB)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(site), str(REPO)]))
    out = tmp_path / "o"
    proc = subprocess.run([sys.executable, "-m", "objcomp_replay", "simulate", "--task",
                           "search", "--method", "pomdp", "--workers", "2", "--out", str(out),
                           "--quiet"], capture_output=True, text=True, env=env, timeout=300,
                          cwd=tmp_path)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, proc.stderr
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert "libusb-1.0.so.0" in lines[0] and "make setup" in lines[0]
    assert not out.exists(), "work started before the library was checked"


# ------------------------------------------------------------------ reproduce and verify inputs

SHIPPED = REPO / "datasets" / "episodes" / "search_pomdp-hallucination_search-v1_000_s0.mcap"


def test_reproduce_refuses_unusable_recordings_before_any_work(tmp_path, capsys):
    recs = tmp_path / "recs"
    recs.mkdir()
    (recs / "notes.mcap").write_text("a text file, not a recording\n")
    (recs / "empty.mcap").write_bytes(b"")
    (recs / "good.mcap").write_bytes(SHIPPED.read_bytes())
    out = tmp_path / "out"
    line = _one_line(capsys, main(["reproduce", "--experiment", "search-model", "--scenes", "1",
                                   "--recordings", str(recs), "--out", str(out), "--quiet"]))
    assert "2 of 3 file(s) are not usable" in line and "notes.mcap" in line
    assert "empty.mcap" in line and "good.mcap" not in line
    assert "Error" not in line  # no exception class names
    assert not out.exists(), "work started before the inputs were checked"


def test_reproduce_processes_a_cut_recording_and_names_it(tmp_path, capsys):
    recs = tmp_path / "recs"
    recs.mkdir()
    data = SHIPPED.read_bytes()
    (recs / "cut.mcap").write_bytes(data[:len(data) // 2])
    out = tmp_path / "out"
    code = main(["reproduce", "--experiment", "search-model", "--scenes", "1", "--recordings",
                 str(recs), "--out", str(out), "--quiet", "--methods", "best-segmentation",
                 "--max-steps", "1"])
    line = _one_line(capsys, code)
    assert line.startswith("objcomp-replay reproduce: error: 1 damaged recording(s)")
    assert "cut.mcap: " in line and "cut off" in line and "its first step was used" in line
    assert (out / "episodes.csv").is_file() and (out / "report.txt").is_file()


def test_verify_folder_gives_every_unreadable_file_its_own_line(tmp_path, capsys):
    folder = tmp_path / "recs"
    folder.mkdir()
    (folder / "notes.mcap").write_text("a text file\n")
    (folder / "empty.mcap").write_bytes(b"")
    (folder / "noise.mcap").write_bytes(np.random.default_rng(0).bytes(3000))
    code = main(["verify", str(folder), "--no-perception"])
    cap = capsys.readouterr()
    assert code == 2, cap.err
    for name in ("notes.mcap", "empty.mcap", "noise.mcap"):
        assert sum(ln.startswith(f"{name}: unreadable: ") for ln in cap.out.splitlines()) == 1
    assert "3 recording(s): 3 unreadable/damaged, exit 2" in cap.out
    assert len(cap.err.strip().splitlines()) == 1
    assert "Error" not in cap.out + cap.err, cap.out + cap.err
