"""Random bytes at the datagram parser (hypothesis): nothing escapes, nothing is lost."""

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hexlink.link import UdpEndpoint, mavlink

ADDRESS = ("127.0.0.1", 9)


def _packet(text: bytes) -> bytes:
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    return mav.statustext_encode(mavlink.MAV_SEVERITY_INFO, text).pack(mav)


GOOD = _packet(b"after the garbage")


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.binary(max_size=400), max_size=8))
def test_random_datagrams_never_raise_and_never_cost_the_next_one(datagrams):
    endpoint = UdpEndpoint(bind=("127.0.0.1", 0))
    try:
        for data in datagrams:
            for packet in endpoint.parse(data, ADDRESS):
                assert packet.raw in data  # whatever is found really was in the datagram
        # Each datagram is parsed on its own: a good one right after is always served.
        [packet] = endpoint.parse(GOOD, ADDRESS)
        assert packet.msg.get_type() == "STATUSTEXT" and packet.msg.text == "after the garbage"
    finally:
        endpoint.close()


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=200), st.binary(max_size=200))
def test_a_packet_inside_random_bytes_is_found(before, after):
    endpoint = UdpEndpoint(bind=("127.0.0.1", 0))
    try:
        packets = endpoint.parse(before + GOOD + after, ADDRESS)
        assert any(p.raw == GOOD for p in packets)
    finally:
        endpoint.close()
