"""Trial log format: round trip of every topic, schemas in the file, metadata, crash recovery."""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import shutil
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from masc_log_samples import sample_message
from mcap.reader import make_reader

import schemas
from masc.runtime import mcaplog
from schemas.codec import json_schema

MD = {"trial_id": "t1", "participant": "sub-07", "obstacles_s": "[100.0]"}


def _write_all_topics(path: Path, n: int = 5) -> list[tuple[str, schemas.Message, int]]:
    written = []
    with mcaplog.TrialLogWriter(path, MD) as log:
        for i in range(1, n + 1):
            for key in schemas.TOPICS:
                msg = sample_message(key, i, 0.01 * i)
                lt = 5_000_000_000 + i * 10_000_000
                log.write(key, msg, lt)
                written.append((key, msg, lt))
    return written


def test_round_trip_every_topic(tmp_path: Path) -> None:
    path = tmp_path / "trial.mcap"
    written = _write_all_topics(path)
    assert mcaplog.is_finished(path)
    scan = mcaplog.LogScan()
    got = list(mcaplog.read_log(path, scan=scan))
    assert got == written
    assert scan.error is None and not scan.invalid
    assert {k for k, _, _ in got} == set(schemas.TOPICS)
    md = mcaplog.read_metadata(path)
    assert md["participant"] == "sub-07" and md["log_format_version"] == mcaplog.LOG_FORMAT_VERSION


def test_kept_records_decode_as_the_log_reads_back(tmp_path: Path) -> None:
    """``keep``: the writer holds those keys' records; ``decode_records`` gives what
    ``read_log(topics=...)`` gives from the file, also for a compressed log written in
    whole chunks (no flush at every interval)."""
    keep = ("vehicle/state", "wheel/state", "vehicle/event")
    for compressed in (False, True):
        path = tmp_path / f"trial-{compressed}.mcap"
        with mcaplog.TrialLogWriter(path, MD, compressed=compressed, keep=keep) as log:
            for i in range(1, 301):
                for key in schemas.TOPICS:
                    log.write(key, sample_message(key, i, 0.01 * i), 10_000_000 * i)
        assert [k for k, _, _ in log.kept] == [k for k in schemas.TOPICS if k in keep] * 300
        scan = mcaplog.LogScan()
        mem = list(mcaplog.decode_records(log.kept, scan=scan))
        assert mem == list(mcaplog.read_log(path, topics=keep))
        assert scan.counts == {k: 300 for k in keep} and not scan.invalid
        if compressed:
            with path.open("rb") as fh:
                summary = make_reader(fh).get_summary()
            assert summary is not None
            assert len(summary.chunk_indexes) < 300 * 0.01 / 0.1  # fewer than one per 100 ms


def test_chunked_writer_writes_the_bytes_of_the_library_writer(tmp_path: Path) -> None:
    """The compressed logs' writer packs each Message record itself: the file must be byte for
    byte what mcap.Writer writes for the same calls (records, chunks, indexes, summary)."""
    import io

    from mcap.writer import CompressionType, Writer

    from schemas.codec import encode

    outs = []
    for cls in (Writer, mcaplog._ChunkedWriter):
        buf = io.BytesIO()
        w = cls(buf, use_chunking=True, chunk_size=64 * 1024, compression=CompressionType.ZSTD)
        w.start(profile="masc", library="test")
        w.add_metadata("trial", {"a": "1"})
        ids = {}
        for key in schemas.TOPICS:
            sid = w.register_schema(name=key, encoding="jsonschema", data=b"{}")
            ids[key] = w.register_channel(topic=key, message_encoding="json", schema_id=sid)
        for i in range(1, 400):
            for key in schemas.TOPICS:
                msg = sample_message(key, i, 0.01 * i)
                # log times out of order now and then, sequence numbers up to the u32 bound
                lt = 10_000_000 * i - (5_000_000 if i % 7 == 0 else 0)
                w.add_message(ids[key], lt, encode(msg), msg.header.t_mono_ns, (i * 977) % 2**32)
            if i % 150 == 0:
                w.flush()
        w.finish()
        outs.append(buf.getvalue())
    assert len(outs[0]) > 4 * 64 * 1024 / 10  # several chunks
    assert outs[0] == outs[1]


def test_channels_schemas_and_times_in_file(tmp_path: Path) -> None:
    path = tmp_path / "trial.mcap"
    written = _write_all_topics(path, n=2)
    with path.open("rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None
        topics = {ch.topic: ch for ch in summary.channels.values()}
        # every logged topic has its channel even when silent, with its JSON Schema
        for key, spec in schemas.TOPICS.items():
            if spec.logged:
                ch = topics[key]
                assert ch.message_encoding == "json"
                sch = summary.schemas[ch.schema_id]
                assert sch.encoding == "jsonschema"
                assert json.loads(sch.data) == json_schema(spec)
                assert sch.name == spec.type.__name__
        fh.seek(0)
        recs = list(make_reader(fh).iter_messages(log_time_order=False))
    assert len(recs) == len(written)
    for (_s, ch, rec), (key, msg, lt) in zip(recs, written, strict=True):
        assert ch.topic == key
        assert rec.log_time == lt
        assert rec.publish_time == msg.header.t_mono_ns  # kept apart from log_time
        assert rec.sequence == msg.header.seq
    assert mcaplog.scan_log(path).schemas["vehicle/state"] == json_schema(
        schemas.topic("vehicle/state")
    )


def test_writer_rejects_wrong_type_unknown_key_and_identifying_metadata(tmp_path: Path) -> None:
    with mcaplog.TrialLogWriter(tmp_path / "a.mcap", MD) as log:
        with pytest.raises(TypeError):
            log.write("vehicle/state", sample_message("wheel/state"), 0)
        with pytest.raises(KeyError):
            log.write("no/such", sample_message("wheel/state"), 0)
    for bad in (
        {"participant": "Jane Doe"},
        {"email": "x"},
        {"study": "mail j@example.org"},
        {"name": "sub-01"},
        {"condition": "Jane Doe"},
    ):
        with pytest.raises(mcaplog.IdentifyingMetadataError):
            mcaplog.TrialLogWriter(tmp_path / "b.mcap", bad)


def test_file_finished_even_on_exception(tmp_path: Path) -> None:
    path = tmp_path / "trial.mcap"
    with pytest.raises(RuntimeError), mcaplog.TrialLogWriter(path, MD) as log:
        log.write("wheel/state", sample_message("wheel/state", 1, 0.0), 0)
        raise RuntimeError("boom")
    assert mcaplog.is_finished(path)
    assert len(list(mcaplog.read_log(path))) == 1


def _states(n: int, dt_ns: int = 10_000_000):
    for i in range(1, n + 1):
        yield "vehicle/state", sample_message("vehicle/state", i, i * 0.01), i * dt_ns


def test_truncated_prefixes_yield_prefix_of_messages(tmp_path: Path) -> None:
    path = tmp_path / "full.mcap"
    written = list(_states(300))
    with mcaplog.TrialLogWriter(path, MD) as log:
        for k, m, lt in written:
            log.write(k, m, lt)
    data = path.read_bytes()
    rng = np.random.default_rng(7)
    cut_path = tmp_path / "cut.mcap"
    prev = -1
    for cut in sorted(rng.integers(0, len(data), 40).tolist()):
        cut_path.write_bytes(data[:cut])
        got = list(mcaplog.read_log(cut_path))
        assert got == written[: len(got)]
        assert len(got) >= prev
        prev = len(got)
        assert not mcaplog.is_finished(cut_path)
        if cut > 2000:  # past header, metadata and channel records
            assert mcaplog.read_metadata(cut_path)["trial_id"] == "t1"


def test_open_writer_loses_at_most_200ms(tmp_path: Path) -> None:
    """Snapshot the file while the writer is still open (what a crash would leave)."""
    path = tmp_path / "live.mcap"
    snap = tmp_path / "snap.mcap"
    rng = np.random.default_rng(3)
    stops = set(rng.integers(20, 1000, 12).tolist())
    log = mcaplog.TrialLogWriter(path, MD)
    try:
        for k, m, lt in _states(1000):
            log.write(k, m, lt)
            if m.header.seq in stops:
                shutil.copyfile(path, snap)
                got = list(mcaplog.read_log(snap))
                last = got[-1][2] if got else 0
                assert lt - last <= 200_000_000, (m.header.seq, len(got))
                assert [g[1].header.seq for g in got] == list(range(1, len(got) + 1))
    finally:
        log.close()


def _child_writer(path: str, progress) -> None:  # runs in a forked process until killed
    log = mcaplog.TrialLogWriter(path, MD)
    i = 0
    while True:
        i += 1
        lt = i * 10_000_000
        log.write("vehicle/state", sample_message("vehicle/state", i, i * 0.01), lt)
        progress.value = lt  # written to the writer (not necessarily flushed)


def test_sigkilled_writer_file_is_recoverable(tmp_path: Path) -> None:
    path = tmp_path / "killed.mcap"
    ctx = mp.get_context("fork")
    progress = ctx.Value("q", 0)
    proc = ctx.Process(target=_child_writer, args=(str(path), progress))
    proc.start()
    try:
        while progress.value < 3_000_000_000 and proc.is_alive():  # 3 s of log time
            time.sleep(0.005)
        os.kill(proc.pid, signal.SIGKILL)
        proc.join(10)
        known = progress.value
    finally:
        if proc.is_alive():
            os.kill(proc.pid, signal.SIGKILL)
    assert proc.exitcode == -signal.SIGKILL
    assert not mcaplog.is_finished(path)
    scan = mcaplog.LogScan()
    got = list(mcaplog.read_log(path, scan=scan))
    assert got, scan.error
    seqs = [m.header.seq for _, m, _ in got]
    assert seqs == list(range(1, len(seqs) + 1))
    # everything up to ~200 ms before the last message known to be written is there
    assert got[-1][2] >= known - 200_000_000
    assert mcaplog.read_metadata(path)["participant"] == "sub-07"
    assert mcaplog.scan_log(path).finished is False
