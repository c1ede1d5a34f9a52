"""Recordings: written while streaming, read back, replayed, and surviving kill -9."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from conftest import record_mock_take, traced_peak

from origami_lab import rig, schedules
from origami_lab.rig import recording, wire


def _record(path, seconds=1.0, **kw):
    return record_mock_take(path, seconds, duties=[0.4, 0.0, 0.2], **kw)


def test_recording_round_trip(tmp_path):
    path = tmp_path / "take.rec"
    sched = schedules.cyclic()
    hello, live = _record(path, calibration={"kind": "test", "coeffs": [1, 2]}, schedule=sched)
    rec = recording.read_recording(path)
    assert rec.header["hello"] == json.loads(json.dumps(hello))
    assert rec.header["calibration"] == {"kind": "test", "coeffs": [1, 2]}
    assert rec.header["schedule"]["name"] == sched.name
    # every sample the host saw while recording is in the file, bit for bit
    overlap = rec.samples[np.isin(rec.samples["seq"], live["seq"])]
    np.testing.assert_array_equal(overlap, live)
    assert rec.stats["crc_errors"] == rec.stats["cobs_errors"] == 0
    assert rec.stats["resyncs"] == 0  # the file starts at a frame boundary


def test_replay_through_the_driver(tmp_path):
    path = tmp_path / "take.rec"
    hello, _ = _record(path)
    rec = recording.read_recording(path)
    with rig.open_rig(f"replay://{path}?speed=max") as r:
        assert r.hello == hello
        r.set_motors([1, 0, 0])  # ignored, but not an error
        got = []
        with pytest.raises(rig.RigDisconnected, match="end of recording"):
            while True:
                got.append(r.read(timeout=0.2))
    np.testing.assert_array_equal(np.concatenate(got), rec.samples)


def test_replay_in_real_time_keeps_the_board_pace(tmp_path):
    path = tmp_path / "take.rec"
    _record(path, seconds=0.6)
    with rig.open_rig(f"replay://{path}?speed=2") as r:
        t0 = time.monotonic()
        with pytest.raises(rig.RigDisconnected):
            while True:
                r.read(timeout=0.2)
        wall = time.monotonic() - t0
    # 0.6 s of board time at 2x: about 0.3 s, not instant (a loaded machine is slower)
    assert 0.2 < wall < 5.0


def test_a_recording_without_samples_says_so(tmp_path):
    path = tmp_path / "take.rec"
    _record(path, seconds=0.2)
    header, _ = recording.read_header(path)
    empty = tmp_path / "empty.rec"
    empty.write_bytes(json.dumps(header).encode() + b"\n" + bytes(range(1, 200)) * 10)
    with rig.open_rig(f"replay://{empty}?speed=max") as r:
        with pytest.raises(rig.RigDisconnected, match="holds no SAMPLE frame"):
            while True:
                r.read(timeout=0.2)
    with rig.open_rig(f"replay://{path}?speed=max") as r:
        n = len(recording.read_recording(path).samples)
        with pytest.raises(rig.RigDisconnected, match=f"after {n} SAMPLE frames"):
            while True:
                r.read(timeout=0.2)


def test_a_newer_recording_format_is_refused_by_name(tmp_path):
    path = tmp_path / "take.rec"
    _record(path, seconds=0.1)
    header, body = recording.read_header(path)
    header["version"] = recording.VERSION + 1
    path.write_bytes(json.dumps(header).encode() + b"\n" + body)
    with pytest.raises(
        recording.RecordingError, match=rf"take\.rec: .*version {recording.VERSION + 1}"
    ):
        recording.read_recording(path)


def test_a_failing_disk_ends_the_stream_loudly(tmp_path):
    """A recorder that cannot write (disk full) stops the rig with its reason, never
    silently: what was flushed before stays on disk."""
    path = tmp_path / "take.rec"
    with rig.open_rig("mock://?seed=4&speed=max") as r:
        r.start_stream(100)
        rec = r.record(path, flush_s=0.0)
        r.read_for(0.2)
        flushed = rec.flushed_bytes

        def full(data):
            raise OSError(28, "No space left on device")

        rec._f.write = full
        with pytest.raises(
            rig.RigDisconnected,
            match=r"take\.rec: the recording stopped \(No space left on device\)",
        ):
            while True:
                r.read(timeout=0.2)
    assert flushed > 0 and path.stat().st_size >= flushed
    assert len(recording.read_recording(path).samples) > 0


def test_not_a_recording_names_the_file(tmp_path):
    bad = tmp_path / "notes.txt"
    bad.write_text("hello\nworld\n")
    with pytest.raises(recording.RecordingError, match=r"notes\.txt.*not an origami_lab"):
        recording.read_recording(bad)
    with pytest.raises(rig.RigError, match=r"notes\.txt"):
        rig.open_rig(f"replay://{bad}")
    with pytest.raises(recording.RecordingError, match=r"missing\.rec"):
        recording.read_recording(tmp_path / "missing.rec")


@pytest.mark.parametrize(
    ("hello", "message"),
    [
        ({"firmware": "x"}, r"damaged\.rec: .*'hello'.*missing \['adc_bits'"),
        ("protocol=one", r"damaged\.rec: .*HELLO\.protocol = 'one'"),
    ],
)
def test_a_damaged_header_names_the_file_and_field(tmp_path, hello, message):
    path = tmp_path / "take.rec"
    _record(path, seconds=0.2)
    header, body = recording.read_header(path)
    if isinstance(hello, dict):
        header["hello"] = hello
    else:
        key, value = hello.split("=")
        header["hello"][key] = value
    bad = tmp_path / "damaged.rec"
    bad.write_bytes(json.dumps(header).encode() + b"\n" + body)
    with pytest.raises(rig.RigError, match=message):
        rig.open_rig(f"replay://{bad}?speed=max")


_WRITER = textwrap.dedent(
    """
    import sys
    from origami_lab import rig
    with rig.open_rig("mock://?seed=8&speed=max") as r:
        r.start_stream(200)
        rec = r.record(sys.argv[1], flush_s=0.05)
        r.set_motors([0.3, 0.2, 0.1])
        while True:
            r.read_for(0.2)
            print(rec.flushed_bytes, flush=True)
    """
)


def test_recording_survives_kill_9(tmp_path):
    path = tmp_path / "crash.rec"
    proc = subprocess.Popen([sys.executable, "-c", _WRITER, str(path)], stdout=subprocess.PIPE,
                            text=True)  # fmt: skip
    flushed = 0
    try:
        deadline = time.monotonic() + 60
        while flushed < 30_000 and time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            flushed = int(line)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(10)
        proc.stdout.close()
    assert proc.returncode == -signal.SIGKILL
    assert flushed >= 30_000, "the writer never got going"
    size = path.stat().st_size
    assert size >= flushed
    rec = recording.read_recording(path)
    # every frame in the flushed part decodes: one SAMPLE per frame, numbered without gaps
    header_len = path.read_bytes().index(b"\n") + 1
    frames_flushed = (flushed - header_len) // wire.frame_size("SAMPLE")
    assert len(rec.samples) >= frames_flushed - 1
    assert np.all(np.diff(rec.samples["seq"].astype(int)) % 65536 == 1)
    assert rec.stats["seq_gaps"] == 0
    assert rec.stats["crc_errors"] + rec.stats["cobs_errors"] <= 1  # only a torn last frame


# --- hostile and large files (issue 11, items 6 and 8) ----------------------------------


def _synthetic(path, n_frames: int, hello: dict, body: bytes | None = None) -> bytes:
    """A recording of ``n_frames`` SAMPLE frames (1000 distinct ones, repeated)."""
    frames = b"".join(
        wire.encode_sample(k, 20_000 * k, (500, 510, 520), (0, 0, 0), 0) for k in range(1000)
    )
    header = {"format": recording.FORMAT, "version": recording.VERSION, "hello": hello}
    if body is None:
        body = b"\x00" + frames * (n_frames // 1000)
    path.write_bytes(json.dumps(header).encode() + b"\n" + body)
    return body


@pytest.fixture(scope="module")
def hello():
    with rig.open_rig("mock://?seed=4&speed=max") as r:
        return r.hello


@pytest.mark.parametrize(
    ("raw", "message"),
    [
        ("[" * 100_000 + "]" * 100_000, r"nested deeper than \d+ levels"),
        ("1" + "0" * 400, r"line 1: an integer of 401 digits"),
        ("7" * 5000, r"line 1: an integer of 5000 digits"),
    ],
)
def test_a_hostile_header_names_the_file(tmp_path, hello, raw, message, capsys):
    from origami_lab.cli import main

    path = tmp_path / "deep.rec"
    header = {"format": recording.FORMAT, "version": recording.VERSION, "hello": hello}
    header["calibration"] = "@@"
    text = json.dumps(header).replace('"@@"', raw)
    path.write_bytes(text.encode() + b"\n\x00")
    with pytest.raises(recording.RecordingError, match=rf"deep\.rec: .*{message}"):
        recording.read_recording(path)
    with pytest.raises(rig.RigError, match=rf"deep\.rec: .*{message}"):
        rig.open_rig(f"replay://{path}")
    assert main(["monitor", f"replay://{path}"]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err and "deep.rec" in err


def test_a_folder_given_as_a_recording_is_named(tmp_path):
    with pytest.raises(recording.RecordingError, match=rf"{tmp_path.name}: .*is a folder"):
        recording.read_recording(tmp_path)
    with pytest.raises(rig.RigError, match="is a folder"):
        rig.open_rig(f"replay://{tmp_path}")


def test_a_header_version_of_true_is_not_version_1(tmp_path, hello):
    path = tmp_path / "take.rec"
    _synthetic(path, 1000, hello)
    header, body = recording.read_header(path)
    header["version"] = True
    path.write_bytes(json.dumps(header).encode() + b"\n" + body)
    with pytest.raises(recording.RecordingError, match=r"take\.rec: .*version true"):
        recording.read_recording(path)


def test_garbage_after_a_valid_header_is_an_error_not_an_empty_recording(tmp_path, hello):
    path = tmp_path / "garbage.rec"
    rng = np.random.default_rng(0)
    _synthetic(path, 0, hello, body=rng.integers(0, 256, 100_000, dtype=np.uint8).tobytes())
    with pytest.raises(recording.RecordingError, match=r"garbage\.rec: .*no frame.*100000 bytes"):
        recording.read_recording(path)


def test_a_recording_cut_inside_its_first_frame_is_empty_not_an_error(tmp_path, hello):
    # the promise of the module: an interrupted recording keeps what it flushed
    path = tmp_path / "cut.rec"
    full = _synthetic(path, 1000, hello)
    _synthetic(path, 0, hello, body=full[:20])
    rec = recording.read_recording(path)
    assert len(rec.samples) == 0 and rec.stats["frames"] == 0


def test_reading_a_recording_streams_its_bytes(tmp_path, hello):
    path = tmp_path / "long.rec"
    _synthetic(path, 320_000, hello)  # 8 MB: 12x its size before, about 2x now
    size = path.stat().st_size
    rec, peak = traced_peak(lambda: recording.read_recording(path))
    assert len(rec.samples) == 320_000
    assert peak < 3 * size, f"peak {peak / size:.1f}x the file's {size / 1e6:.1f} MB"


def test_replay_refuses_a_recording_beyond_its_bound(tmp_path, hello, monkeypatch):
    path = tmp_path / "long.rec"
    _synthetic(path, 20_000, hello)
    monkeypatch.setattr(recording, "MAX_REPLAY_BYTES", 100_000)
    with pytest.raises(rig.RigError, match=r"long\.rec: .*0\.5 MB.*at most 0\.1 MB.*read_rec"):
        rig.open_rig(f"replay://{path}")
    assert len(recording.read_recording(path).samples) == 20_000  # read_recording streams


def test_reading_a_long_recording_shows_progress(tmp_path, hello, monkeypatch):
    bars = []

    class Bar:  # stands in for tqdm.auto.tqdm
        def __init__(self, **kw):
            self.kw, self.n = kw, 0
            bars.append(self)

        def update(self, n):
            self.n += n

        def close(self):
            self.closed = True

    monkeypatch.setattr(recording, "tqdm", Bar)
    path = tmp_path / "long.rec"
    _synthetic(path, 40_000, hello)
    recording.read_recording(path)
    (bar,) = bars
    assert bar.n == bar.kw["total"] == len(recording.read_header(path)[1])
    assert bar.closed and bar.kw["delay"] > 0 and not bar.kw["disable"]


def test_a_stack_recording_replays_its_samples_in_time(tmp_path):
    """Six channels: replay:// times the frames with the recording's own channel count
    (it took every SAMPLE for a three-channel one of the wrong length: none was timed, the
    replay played at once and ended saying it held no SAMPLE frame)."""
    path = tmp_path / "stack.rec"
    record_mock_take(path, 1.0, url="mock://?modules=2&seed=4&speed=max", rate_hz=50)
    header, body = recording.read_header(path)
    n = len(recording.read_recording(path).samples)
    assert header["hello"]["n_channels"] == 6 and n > 20
    _, t, n_timed = wire.sample_times(body, n_channels=6)
    assert n_timed == n and 0.9 < t[-1] < 1.1  # board time [s], not wall time
    with rig.open_rig(f"replay://{path}?speed=max") as r:
        assert r.serial._n_samples == n
        with pytest.raises(rig.RigDisconnected, match=f"after {n} SAMPLE frames"):
            while True:
                r.read(timeout=0.2)


def test_a_recording_with_a_reboot_is_paced_through_both_boots(tmp_path):
    """A board that rebooted mid-recording starts its clock again: the replay's pacing
    carries on from where the first boot ended (it went back to 0 there, and a search in
    times that run back sent the second boot's samples at once)."""
    path = tmp_path / "take.rec"
    hello, _ = _record(path, seconds=0.5)
    _, body = recording.read_header(path)
    fields = {f.name: hello[f.name] for f in wire.MESSAGES["HELLO"].fields if f.name in hello}
    twice = tmp_path / "rebooted.rec"
    twice.write_bytes(path.read_bytes() + wire.encode("HELLO", 0, **fields) + body)
    _, t, _ = wire.sample_times(body)
    with rig.open_rig(f"replay://{twice}?speed=max") as r:
        times = r.serial._times
    assert np.all(np.diff(times) >= 0)
    assert times[-1] > 1.9 * t[-1]  # both boots' time, one after the other
