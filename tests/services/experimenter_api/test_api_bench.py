"""`masc bench api` runs end to end on a real router and service process: the request mix is
answered without an error alone and with live streams open, and the streams carry trace events."""

import pytest

from services.experimenter_api.api_bench import bench_api


@pytest.mark.bus
@pytest.mark.slow
def test_api_bench_measures_with_streams_open():
    f = bench_api(streams=2, requests=24, warmup_s=1.5)
    assert f["api_requests_per_run"] == 24 and f["api_streams"] == 2
    assert 0 < f["api_alone_p50_ms"] <= f["api_alone_p99_ms"]
    assert 0 < f["api_streaming_p50_ms"] <= f["api_streaming_p99_ms"] <= f["api_streaming_max_ms"]
    assert f["api_events_per_stream_per_s"] > 1.0, "the live streams carried the attempt's traces"
    assert f["bus_messages_published"] > 100
