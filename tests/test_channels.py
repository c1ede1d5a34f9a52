"""Channels as data (issue 13): n tendons end to end, the truth as a declared side
channel, the readout chain from HELLO, old recordings, an import graph without cycles."""

from __future__ import annotations

import ast
import json
import pathlib

import numpy as np
import pytest

from origami_lab import bridge, kinematics, rig
from origami_lab.calibration import TendonMaps
from origami_lab.geometry import ManipulatorGeometry, even_tendon_angles
from origami_lab.reconstruction import Estimator, reconstruct
from origami_lab.rig import recording, wire
from origami_lab.viewer.scene import ManipulatorScene

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _drive(r, duties, seconds):
    r.set_motors(duties)
    return r.read_for(seconds)


def test_four_tendons_end_to_end_geometry_plant_wire_driver_reconstruction_scene():
    g = ManipulatorGeometry(tendon_angles=even_tendon_angles(4))
    with rig.open_rig("mock://?tendons=4&seed=3&speed=max") as r:
        assert r.hello["n_channels"] == 4 and r.n_channels == 4
        assert r.truth_source.geometry == g
        r.start_stream(50)
        parts = [r.read_for(0.5)]
        for k in range(4):  # pull each tendon in turn, then let it go
            duties = np.zeros(4)
            duties[k] = 0.8
            parts.append(_drive(r, duties, 0.6))
            parts.append(_drive(r, -duties, 0.6))
        with pytest.raises(ValueError, match="4 values"):
            r.set_motors([0.1, 0.0, 0.0])
        s = np.concatenate(parts)
        truth = r.truth(s["t"])
        assert s.dtype == wire.sample_dtype(4) and s["counts"].shape[1] == 4
        assert truth.lengths.shape == (len(s), 4)
        # every motor moved its own tendon
        assert np.all(truth.lengths.min(axis=0) < g.rest_length - 5e-3)
        # calibrate against the truth, reconstruct, and land near the true tip
        maps = TendonMaps.fit(r.chain.ohms(s["counts"]), truth.lengths, degree=2)
        traj = reconstruct(s, Estimator(r.chain, maps, g, fs_hz=50, cutoff_hz=None))
    assert traj.lengths.shape == (len(s), 4)
    err = np.linalg.norm(traj.tip - truth.tip, axis=-1)
    assert np.median(err) < 3e-3, np.median(err)
    scene = ManipulatorScene(geometry=g)
    assert sum(p.startswith("/origami/tendons/") for p in scene.paths) == 4 * g.n_links
    m = scene.transforms(kinematics.Config(*(np.asarray(x)[-1] for x in traj.config)))
    assert np.all(np.isfinite(m))


def test_the_truth_is_declared_on_simulated_rigs_and_none_on_a_recording(tmp_path):
    path = tmp_path / "take.rec"
    with rig.open_rig("mock://?seed=1&speed=max") as r:
        r.record(path)
        r.start_stream(50)
        s = _drive(r, [0.5, 0.0, 0.0], 0.5)
        now = r.truth()
        lengths, _, tip = r.serial.truth_now()
        np.testing.assert_allclose(now.lengths, lengths)
        np.testing.assert_allclose(now.tip, tip)
        at = r.truth(s["t"])
        assert at.lengths.shape == (len(s), 3) and at.tip.shape == (len(s), 3)
        assert at.t[-1] <= now.t
    with rig.open_rig(f"replay://{path}?speed=max") as played:
        assert played.truth() is None and played.truth_source is None


@pytest.mark.parametrize("chain", ["paper", "amplified"])
def test_hello_declares_the_readout_and_the_host_decodes_with_it(chain):
    with rig.open_rig(f"mock://?chain={chain}&seed=2&speed=max&noise=0") as r:
        assert r.hello["chain"] == wire.CHAINS[chain]
        assert r.chain == r.truth_source._plant.params.sensor.chain
        r.start_stream(50)
        s = _drive(r, [0.6, 0.0, 0.0], 0.4)
        thread = r.truth_source.tendons[0]
        true_r = thread.resistance(r.truth(s["t"]).lengths[:, 0])
        ohms = r.chain.ohms(s["counts"][:, 0])
        # within a few counts of resolution: the right chain, no extra argument
        assert np.median(np.abs(ohms - true_r)) < 5 * float(np.max(r.chain.resolution_ohm(true_r)))


def test_a_chain_that_does_not_match_the_board_is_refused():
    with pytest.raises(rig.RigError, match="declares the 'amplified' readout"):
        rig.open_rig("mock://?chain=amplified&speed=max", chain=bridge.paper_chain())
    wrong_adc = bridge.ReadoutChain(bridge.PAPER_BRIDGE, bridge.ADC(bits=12))
    with pytest.raises(rig.RigError, match="10 bits on 5 V"):
        rig.open_rig("mock://?speed=max", chain=wrong_adc)
    with rig.open_rig("mock://?speed=max", chain=bridge.paper_chain()) as r:
        assert r.chain == bridge.paper_chain()


def _v1_recording(path: pathlib.Path, n: int = 40) -> None:
    """A recording as origami_lab wrote it before protocol 2: built here byte by byte
    with the old layout (3 channels, no readout in HELLO, 8-bit flags)."""
    hello = dict(firmware="origami_rig", fw_version=(0, 1, 0), protocol=1, board_id=7,
                 adc_bits=10, n_channels=3, rate_min_hz=1, rate_max_hz=400)  # fmt: skip
    header = {"format": recording.FORMAT, "version": 1, "protocol": 1, "url": "mock://",
              "hello": {**hello, "fw_version": list(hello["fw_version"])}}  # fmt: skip
    body = b"\x00" + wire.encode("HELLO", 0, version=1, **hello)
    for k in range(n):
        flags = wire.FLAGS_V1["LIMIT_2"] if k % 2 else wire.FLAGS_V1["WATCHDOG"]
        fields = dict(t_us=20_000 * k, counts=(500 + k, 510, 520), motors=(100, -200, 0))
        body += wire.encode("SAMPLE", k + 1, version=1, flags=flags, **fields)
    path.write_bytes(json.dumps(header).encode() + b"\n" + body)


def test_a_recording_in_protocol_1_still_reads_and_replays(tmp_path):
    path = tmp_path / "old.rec"
    _v1_recording(path)
    rec = recording.read_recording(path, progress=False)
    assert len(rec.samples) == 40 and rec.stats["version_errors"] == 0
    np.testing.assert_array_equal(rec.samples["counts"][:, 0], 500 + np.arange(40))
    np.testing.assert_allclose(rec.samples["t"], 0.02 * np.arange(40))
    limit2 = (rec.samples["flags"] & wire.FLAG_LIMITS[1]) != 0
    watchdog = (rec.samples["flags"] & wire.FLAG_WATCHDOG) != 0
    assert list(limit2) == [k % 2 == 1 for k in range(40)] and np.all(limit2 ^ watchdog)
    with rig.open_rig(f"replay://{path}?speed=max") as r:
        got = []
        with pytest.raises(rig.RigDisconnected, match="end of recording"):
            while True:
                got.append(r.read(timeout=0.1))
    replayed = np.concatenate(got)
    np.testing.assert_array_equal(replayed["counts"], rec.samples["counts"])
    np.testing.assert_array_equal(replayed["flags"], rec.samples["flags"])


def test_speed_max_means_one_thing_everywhere():
    from origami_lab.rig import protocol_mock, protocol_replay, sim

    assert protocol_mock._parse("mock://?speed=max")["speed"] is None
    assert protocol_replay._parse("replay://x.rec?speed=max")[1] is None
    assert sim._parse("sim://?speed=max")["speed"] is None


def _imports(path: pathlib.Path, package: str) -> set[str]:
    mod = ".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
    out = set()
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):  # imports only for type checkers run nothing
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            node.body = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            out |= {n for n in names if n.startswith(package)}
        elif isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith(package)}
    out.discard(mod)
    return out


def test_the_import_graph_of_the_library_has_no_cycle():
    """Imports anywhere in a module count, deferred ones too (driver ↔ recording was one)."""
    files = {
        ".".join(p.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__"): p
        for p in (ROOT / "origami_lab").rglob("*.py")
    }
    graph = {m: {d for d in _imports(p, "origami_lab") if d in files} for m, p in files.items()}
    # a package's __init__ re-exporting its modules is not a cycle of the modules
    graph = {m: {d for d in ds if not m.startswith(d + ".")} for m, ds in graph.items()}
    seen, stack, path = set(), set(), []

    def visit(m):
        if m in stack:
            raise AssertionError(" → ".join([*path[path.index(m) :], m]))
        if m in seen:
            return
        stack.add(m)
        path.append(m)
        for d in sorted(graph[m]):
            visit(d)
        stack.discard(m)
        path.pop()
        seen.add(m)

    for m in sorted(graph):
        visit(m)
