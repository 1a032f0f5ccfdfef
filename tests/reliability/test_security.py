"""The security model of docs/reliability.md, checked: a tls:// scheduler needs the
campaign's certificates (mutual TLS with distributed's Security), a tcp:// address off this
machine is warned about, and the embedded cluster's HTTP servers listen on loopback and
serve nothing."""

from __future__ import annotations

import datetime
import ipaddress
import os
import urllib.error
import urllib.request
from pathlib import Path

import psutil
import pytest

from .conftest import cli, write_campaign


def certificate_authority(folder: Path, name: str) -> dict[str, Path]:
    """A CA and a certificate it signs (for 127.0.0.1), as PEM files: ca, cert, key."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import NameOID

    now = datetime.datetime.now(datetime.UTC)

    def build(subject, issuer, public_key, signing_key, ca: bool):
        builder = (x509.CertificateBuilder().subject_name(subject).issuer_name(issuer)
                   .public_key(public_key).serial_number(x509.random_serial_number())
                   .not_valid_before(now - datetime.timedelta(hours=1))
                   .not_valid_after(now + datetime.timedelta(days=1))
                   .add_extension(x509.BasicConstraints(ca=ca, path_length=None),
                                  critical=True))
        if not ca:
            builder = builder.add_extension(x509.SubjectAlternativeName(
                [x509.IPAddress(ipaddress.ip_address("127.0.0.1"))]), critical=False)
        return builder.sign(signing_key, hashes.SHA256())

    ca_key, key = ec.generate_private_key(ec.SECP256R1()), ec.generate_private_key(
        ec.SECP256R1())
    ca_name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, f"{name} CA")])
    leaf_name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)])
    ca = build(ca_name, ca_name, ca_key.public_key(), ca_key, True)
    leaf = build(leaf_name, ca_name, key.public_key(), ca_key, False)
    files = {"ca": folder / f"{name}-ca.pem", "cert": folder / f"{name}-cert.pem",
             "key": folder / f"{name}-key.pem"}
    files["ca"].write_bytes(ca.public_bytes(serialization.Encoding.PEM))
    files["cert"].write_bytes(leaf.public_bytes(serialization.Encoding.PEM))
    files["key"].write_bytes(key.private_bytes(serialization.Encoding.PEM,
                                               serialization.PrivateFormat.PKCS8,
                                               serialization.NoEncryption()))
    return files


@pytest.fixture(scope="module")
def campaign(tmp_path_factory, project_fmus) -> Path:
    root = tmp_path_factory.mktemp("security")
    return write_campaign(root, "secure", 2, 1,
                          {"plant.Ixx": {"distribution": "uniform", "relative": 0.2}}, base={})


@pytest.fixture(scope="module")
def tls_scheduler(tmp_path_factory):
    """A tls:// cluster whose scheduler, workers and clients need certificates of one CA."""
    from distributed import LocalCluster
    from distributed.security import Security

    folder = tmp_path_factory.mktemp("pki")
    good, other = certificate_authority(folder, "cluster"), certificate_authority(folder,
                                                                                  "other")
    security = Security(tls_ca_file=str(good["ca"]), require_encryption=True,
                        **{f"tls_{role}_{kind}": str(good[kind])
                           for role in ("scheduler", "worker", "client")
                           for kind in ("cert", "key")})
    with LocalCluster(n_workers=1, threads_per_worker=1, protocol="tls://",
                      security=security, host="127.0.0.1", dashboard_address=None) as cluster:
        yield cluster.scheduler_address, good, other


def test_tls_scheduler_with_the_campaigns_certificates(campaign, tls_scheduler, tmp_path,
                                                       capfd):
    address, good, _ = tls_scheduler
    outcome = cli(["sweep", campaign, "--scheduler", address, "--tls-ca-file", good["ca"],
                   "--tls-cert", good["cert"], "--tls-key", good["key"], "--out",
                   tmp_path / "out", "--no-plots", "--no-progress"], capfd)
    assert outcome.code == 0 and not outcome.lines, outcome.stderr
    assert "2 ok, 0 failed of 2" in outcome.stdout


@pytest.mark.parametrize("given, code, message", [
    (["ca"], 2, "dask's TLS is mutual"),
    ([], 2, "dask's TLS is mutual"),
    (["other"], 3, "cannot connect within 2 s"),  # a certificate the scheduler does not trust
    (["tcp"], 3, "cannot connect within 2 s"),  # plain tcp:// to a TLS port
    (["missing"], 2, "no such file"),
])
def test_tls_scheduler_refuses_what_it_cannot_trust(campaign, tls_scheduler, tmp_path, capfd,
                                                    given, code, message):
    address, good, other = tls_scheduler
    options = ["--connect-timeout", "2"]
    if given == ["ca"]:
        options += ["--tls-ca-file", good["ca"]]
    elif given == ["other"]:
        options += ["--tls-ca-file", good["ca"], "--tls-cert", other["cert"], "--tls-key",
                    other["key"]]
    elif given == ["tcp"]:
        address = address.replace("tls://", "tcp://")
    elif given == ["missing"]:
        options += ["--tls-ca-file", tmp_path / "missing.pem", "--tls-cert", good["cert"]]
    outcome = cli(["sweep", campaign, "--scheduler", address, *options, "--out",
                   tmp_path / "out", "--no-plots", "--no-progress"], capfd)
    assert outcome.code == code, outcome.stderr
    assert len(outcome.lines) == 1 and message in outcome.lines[0], outcome.stderr
    assert not (tmp_path / "out" / "samples.csv").exists()


def test_tcp_scheduler_off_this_machine_is_warned_about(campaign, tmp_path, capfd):
    # 192.0.2.0/24 is TEST-NET-1 (RFC 5737): never a real host, whatever the network does
    outcome = cli(["sweep", campaign, "--scheduler", "tcp://192.0.2.1:8786",
                   "--connect-timeout", "1", "--out", tmp_path / "out", "--no-progress"],
                  capfd)
    assert outcome.code == 3, outcome.stderr
    assert len(outcome.lines) == 2, outcome.stderr
    assert "warning" in outcome.lines[0] and "neither authenticated nor encrypted" in \
        outcome.lines[0]
    assert "cannot connect" in outcome.lines[1] or "does not speak dask" in outcome.lines[1]


def test_embedded_cluster_http_servers_are_loopback_and_empty():
    from distributed import Client

    from quadcosim.campaigns.execute import local_cluster

    with local_cluster(1) as cluster, Client(cluster) as client:
        links = [cluster.dashboard_link.rsplit("/", 1)[0]]
        for port in client.run(lambda dask_worker: dask_worker.http_server.port).values():
            links.append(f"http://127.0.0.1:{port}")
        hosts = {w["host"] for w in client.scheduler_info(n_workers=-1)["workers"].values()}
        assert hosts == {"127.0.0.1"}
        workers = [psutil.Process(pid) for pid in client.run(os.getpid).values()]
        listening = {c.laddr.ip for w in workers for c in w.net_connections("inet")
                     if c.status == psutil.CONN_LISTEN}
        assert listening == {"127.0.0.1"}, listening  # nothing reachable from elsewhere
        assert cluster.scheduler.http_server is not None
        for link in links:
            assert link.startswith("http://127.0.0.1:"), link
            for route in ("/status", "/metrics", "/json/identity.json", "/info/main/workers.html",
                          "/health"):
                with pytest.raises(urllib.error.HTTPError) as refused:
                    urllib.request.urlopen(link + route, timeout=5)
                assert refused.value.code == 404, (link, route)
