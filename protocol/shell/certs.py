"""Certificates of a secured run: one CA and one leaf per process identity.

Zenoh's TLS links authenticate both ends (mTLS) against the run's CA, and its access
control names a process by its certificate's common name, so the identity a process
signs with *is* its name in the ACL (:func:`protocol.shell.session.access_control`). Built
with the ``cryptography`` package (no ``openssl`` binary needed); keys are EC P-256.
"""

from __future__ import annotations

import datetime
import ipaddress
import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from protocol.errors import CosimError

__all__ = ["IDENTITIES", "LEAVES", "VEHICLE_BASES", "CertPaths", "cert_paths", "make_certs",
           "vehicle_identities"]

LEAVES = ("world_sim", "uav_observer", "ugv_observer", "ugv_planner", "recorder", "launcher",
          "ros2_bridge")
"""The process identities of every run; each gets a certificate with this CN."""
IDENTITIES = (*LEAVES, "router")
"""Every identity a run can have: the router's certificate is made only for a run that
has a router (``make_certs(router=True)``), as only clients let it forward anything."""
VALID_DAYS = 30
VEHICLE_BASES = ("ugv_planner", "ugv_observer", "uav_observer")
"""The identities a fleet has once per vehicle, as ``<base>-<vehicle id>``
(protocol.fleet_processes.node_name): a fleet's certificate folder holds one for each of its
vehicles' processes (protocol.fleet_processes.vehicle_processes)."""


def vehicle_identities(folder: str | Path) -> tuple[str, ...]:
    """The fleet vehicles' identities whose certificates ``folder`` holds, sorted."""
    return tuple(sorted(p.stem for p in Path(folder).glob("*.pem")
                        if p.stem.partition("-")[0] in VEHICLE_BASES
                        and p.stem.partition("-")[2]))


@dataclass(frozen=True, slots=True)
class CertPaths:
    """PEM files one process needs: the CA, its own certificate and key."""

    ca: Path
    certificate: Path
    key: Path


def cert_paths(folder: str | Path, identity: str) -> CertPaths:
    """Where ``identity``'s files live in ``folder``; raises when one is missing."""
    base = Path(folder)
    paths = CertPaths(base / "ca.pem", base / f"{identity}.pem", base / f"{identity}.key")
    for path in (paths.ca, paths.certificate, paths.key):
        if not path.is_file():
            raise CosimError(f"--secure {base}: {path.name} is missing (make the files with "
                             "`cosim certs DIR`)")
    return paths


def make_certs(folder: str | Path, identities: Iterable[str] = LEAVES,
               hosts: Iterable[str] = (), router: bool = False) -> list[Path]:
    """Write ``ca.pem`` and ``<identity>.pem/.key`` for each identity (and the router's
    with ``router``); the paths written.

    Every certificate names localhost and 127.0.0.1, plus ``hosts`` (DNS names or IP
    addresses that processes connect to across hosts: TLS checks the name connected to).
    """
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    base = Path(folder)
    if base.exists() and not base.is_dir():
        raise CosimError(f"{base} is a file, not a folder")
    base.mkdir(parents=True, exist_ok=True)
    identities = [*identities, *(["router"] if router else [])]
    now = datetime.datetime.now(datetime.UTC)
    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "cosim run CA")])
    ca = (x509.CertificateBuilder().subject_name(ca_name).issuer_name(ca_name)
          .public_key(ca_key.public_key()).serial_number(x509.random_serial_number())
          .not_valid_before(now - datetime.timedelta(minutes=5))
          .not_valid_after(now + datetime.timedelta(days=VALID_DAYS))
          .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
          .add_extension(x509.KeyUsage(False, False, False, False, False, True, True, False,
                                       False), critical=True)
          .sign(ca_key, hashes.SHA256()))
    written = [_write(base / "ca.pem", ca.public_bytes(serialization.Encoding.PEM))]
    # Every process listens and connects on loopback: the name checked is localhost/127.0.0.1.
    names = x509.SubjectAlternativeName([_name(h) for h in ("localhost", "127.0.0.1", *hosts)])
    usage = x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH,
                                   ExtendedKeyUsageOID.CLIENT_AUTH])
    for identity in identities:
        key = ec.generate_private_key(ec.SECP256R1())
        leaf = (x509.CertificateBuilder()
                .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, identity)]))
                .issuer_name(ca_name).public_key(key.public_key())
                .serial_number(x509.random_serial_number())
                .not_valid_before(now - datetime.timedelta(minutes=5))
                .not_valid_after(now + datetime.timedelta(days=VALID_DAYS))
                .add_extension(names, critical=False).add_extension(usage, critical=False)
                .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
                .sign(ca_key, hashes.SHA256()))
        written.append(_write(base / f"{identity}.pem",
                              leaf.public_bytes(serialization.Encoding.PEM)))
        written.append(_write(base / f"{identity}.key", key.private_bytes(
            serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
            serialization.NoEncryption()), private=True))
    return written


def _name(host: str) -> Any:
    from cryptography import x509

    try:
        return x509.IPAddress(ipaddress.ip_address(host))
    except ValueError:
        return x509.DNSName(host)


def _write(path: Path, data: bytes, private: bool = False) -> Path:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600 if private else 0o644)
    with os.fdopen(fd, "wb") as f:
        f.write(data)
    return path
