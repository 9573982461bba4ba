"""The fast chunk decoder yields exactly what the mcap library yields."""

from mcap.reader import make_reader

from vsctl.logio.reader import scan


def test_fast_chunk_decoding_equals_the_mcap_reader(short_log):
    with open(short_log, "rb") as f:
        expected: dict[str, list[tuple[int, int, int, bytes]]] = {}
        for _schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            expected.setdefault(channel.topic, []).append(
                (message.sequence, message.log_time, message.publish_time, bytes(message.data)))
    got = {ch.topic: list(zip(ch.sequence, ch.log_time, ch.publish_time, ch.data, strict=True))
           for ch in scan(short_log).channels.values()}
    assert got == expected


def test_topic_filter_skips_other_channels(short_log):
    raw = scan(short_log, topics={"/rig/camera"})
    counts = {ch.topic: len(ch.data) for ch in raw.channels.values()}
    assert counts["/rig/camera"] == 90
    assert all(n == 0 for topic, n in counts.items() if topic != "/rig/camera")
