"""``hexlink companion``'s ground-station options: --signing-key and --gcs-bind."""

import subprocess

from sitl_helpers import Probe, Process, free_udp_port, hexlink_command, hexsim_command

from hexlink.link import UdpEndpoint, mavlink
from hexlink.signing import key_from_passphrase


def test_with_a_signing_key_everything_the_companion_sends_is_signed(tmp_path):
    key_file = tmp_path / "key.txt"
    key_file.write_text("correct horse battery staple\n")
    key = key_from_passphrase("correct horse battery staple")
    gcs_port, plant_port = free_udp_port(), free_udp_port()
    with Process(hexsim_command("plant", "--port", str(plant_port))), \
            Process(hexlink_command("companion", "--plant", f"127.0.0.1:{plant_port}",
                                    "--gcs-port", str(gcs_port), "--signing-key", str(key_file))), \
            Probe(("127.0.0.1", gcs_port)) as gcs:
        gcs.endpoint.close()
        gcs.endpoint = UdpEndpoint(("127.0.0.1", 0), src_system=255, src_component=190, signing_key=key)
        heartbeat = gcs.wait_for(
            lambda m: m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1 and m.get_srcComponent() == 1,
            15.0, "the vehicle's HEARTBEAT")
        assert heartbeat._signed
        assert heartbeat.type == mavlink.MAV_TYPE_HEXAROTOR


def test_a_missing_signing_key_file_is_one_sentence(tmp_path):
    proc = subprocess.run(hexlink_command("companion", "--gcs-port", str(free_udp_port()),
                                          "--signing-key", str(tmp_path / "nope.key")),
                          capture_output=True, text=True, timeout=60, check=False)
    assert proc.returncode == 2
    assert "nope.key" in proc.stderr and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
