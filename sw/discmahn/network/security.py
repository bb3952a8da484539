"""Who may speak for a camera: a site certificate authority, mutual TLS and Zenoh access control.

Every camera and every robot client holds a certificate signed by the site's CA (made by
`discmahn-soc network certs`); a peer without one cannot open a link (mutual TLS). The certificate's
common name is the identity Zenoh's access control matches: only camera I (`cam-I.<site>`) may
declare `cam/I/from/*` (answer requests to camera I), reply on it and declare `alive/I`; camera J
may ask only on the keys that end in `from/J`, and a robot (`robot.<site>`) only on `from/robot`, so
the asker's name in a key is proven, not claimed. Only camera I may publish on `cam/I/map` (its map
updates); every member of the site may subscribe to them. Every session applies these rules to what it
receives, so an impostor's declaration never reaches the routing tables of an honest peer.
"""
from __future__ import annotations

import datetime
import ipaddress
import os
from dataclasses import dataclass
from pathlib import Path

from discmahn.errors import InputError

CERT_DAYS = 825  # validity of the site CA and of every certificate it signs
ASK_MESSAGES = ["query"]
WATCH_MESSAGES = ["liveliness_query", "declare_liveliness_subscriber"]
SERVE_MESSAGES = ["declare_queryable", "reply", "liveliness_token"]
# robots in the loop (robots.net): robots put their `body` and `goal`, cameras the `command`; anyone hears
SAY_MESSAGES, HEAR_MESSAGES = ["put"], ["declare_subscriber"]


def camera_name(site: str, cam_id: int) -> str:
    """The common name of camera `cam_id`'s certificate."""
    return f"cam-{cam_id}.{site}"


def robot_name(site: str) -> str:
    """The common name shared by robot clients (robots, `network status`, benches)."""
    return f"robot.{site}"


@dataclass(frozen=True)
class Identity:
    """The files one session presents: the site CA it trusts, its certificate and private key."""

    ca: Path
    certificate: Path
    key: Path

    def tls_config(self) -> dict:
        """Zenoh's `transport/link/tls` section: mutual TLS, peers verified against the site CA."""
        cert, key = str(self.certificate), str(self.key)
        return {"root_ca_certificate": str(self.ca), "listen_private_key": key, "listen_certificate": cert,
                "connect_private_key": key, "connect_certificate": cert, "enable_mtls": True,
                "verify_name_on_connect": True}

    def check_common_name(self, expected: str) -> None:
        """Refuse a certificate made for someone else: the other cameras' access control would
        drop everything this session declares, and the camera would never come up."""
        found = common_name(self.certificate)
        if found != expected:
            raise InputError(f"{self.certificate}: certificate is for {found!r}, expected {expected!r}")


def common_name(path: Path) -> str:
    from cryptography import x509
    from cryptography.x509.oid import NameOID

    try:
        cert = x509.load_pem_x509_certificate(path.read_bytes())
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: cannot read certificate ({exc})") from None
    names = cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)
    return str(names[0].value) if names else ""


def access_control(site: str, cam_ids: list[int]) -> dict:
    """The `access_control` section every session of the site uses (default: deny).

    Rules apply to what a session receives; what it sends is its own and is allowed."""
    base = f"discmahn/{site}"
    rules = [{"id": "send", "permission": "allow", "flows": ["egress"],
              "messages": ASK_MESSAGES + WATCH_MESSAGES + SERVE_MESSAGES + SAY_MESSAGES + HEAR_MESSAGES,
              "key_exprs": [f"{base}/**"]},
             {"id": "hear", "permission": "allow", "flows": ["ingress"], "messages": HEAR_MESSAGES,
              "key_exprs": [f"{base}/robot/*/*"]},
             {"id": "robot-say", "permission": "allow", "flows": ["ingress"], "messages": SAY_MESSAGES,
              "key_exprs": [f"{base}/robot/*/body", f"{base}/robot/*/goal"]},
             {"id": "camera-say", "permission": "allow", "flows": ["ingress"], "messages": SAY_MESSAGES,
              "key_exprs": [f"{base}/robot/*/command"]},
             {"id": "watch", "permission": "allow", "flows": ["ingress"], "messages": WATCH_MESSAGES,
              "key_exprs": [f"{base}/alive/*"]},
             {"id": "ask-robot", "permission": "allow", "flows": ["ingress"], "messages": ASK_MESSAGES,
              "key_exprs": [f"{base}/cam/*/from/robot"]}]
    everyone = [camera_name(site, i) for i in cam_ids] + [robot_name(site)]
    subjects = [{"id": "site", "cert_common_names": everyone},
                {"id": "robot", "cert_common_names": [robot_name(site)]}]
    policies = [{"id": "everyone", "rules": ["send", "watch", "hear"], "subjects": ["site"]},
                {"id": "robots", "rules": ["ask-robot", "robot-say"], "subjects": ["robot"]}]
    for i in cam_ids:
        rules += [{"id": f"ask-{i}", "permission": "allow", "flows": ["ingress"], "messages": ASK_MESSAGES,
                   "key_exprs": [f"{base}/cam/*/from/{i}"]},
                  {"id": f"serve-{i}", "permission": "allow", "flows": ["ingress"], "messages": SERVE_MESSAGES,
                   "key_exprs": [f"{base}/cam/{i}/from/*", f"{base}/alive/{i}"]}]
        subjects.append({"id": f"cam-{i}", "cert_common_names": [camera_name(site, i)]})
        policies.append({"id": f"camera-{i}", "rules": [f"ask-{i}", f"serve-{i}", "camera-say"],
                         "subjects": [f"cam-{i}"]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}


# ---- making the certificates ------------------------------------------------------------------

def make_certificates(site: str, cameras: dict[int, str | None], out: Path) -> dict[str, Path]:
    """A new site CA in `out` and one certificate per camera (its endpoint's host as the subject
    alternative name, which peers verify on connect) and one for robot clients; returns the files.

    Private keys are written readable by the owner only. An existing CA is never overwritten: every
    certificate it signed would stop being trusted together with it."""
    from cryptography.hazmat.primitives.asymmetric import ec

    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{out}: cannot make the certificate folder ({exc.strerror})") from None
    if (out / "ca.key").exists():
        raise InputError(f"{out} already holds a site CA (ca.key); remove it to make a new one")
    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_cert = _certificate(f"discmahn site CA {site}", ca_key, ca_key, None, None)
    files = {"ca": _write(out, "ca", ca_key, ca_cert)}
    for cam_id, endpoint in sorted(cameras.items()):
        key = ec.generate_private_key(ec.SECP256R1())
        cert = _certificate(camera_name(site, cam_id), key, ca_key, ca_cert, _host(endpoint))
        files[f"cam{cam_id}"] = _write(out, f"cam{cam_id}", key, cert)
    key = ec.generate_private_key(ec.SECP256R1())
    files["robot"] = _write(out, "robot", key, _certificate(robot_name(site), key, ca_key, ca_cert, "127.0.0.1"))
    return files


def _host(endpoint: str | None) -> str:
    if not endpoint or "/" not in endpoint:
        return "127.0.0.1"
    return endpoint.split("/", 1)[1].rsplit(":", 1)[0].strip("[]")


def _certificate(name: str, key, signer_key, signer_cert, host: str | None):
    """A CA certificate (no signer) or a leaf for `host` signed by the CA, both for server and client use."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    now = datetime.datetime.now(datetime.timezone.utc)
    subject = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)])
    builder = (x509.CertificateBuilder().subject_name(subject).public_key(key.public_key())
               .issuer_name(subject if signer_cert is None else signer_cert.subject)
               .serial_number(x509.random_serial_number())
               .not_valid_before(now - datetime.timedelta(minutes=5))
               .not_valid_after(now + datetime.timedelta(days=CERT_DAYS)))
    if signer_cert is None:
        builder = builder.add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
    else:
        try:
            alt = x509.IPAddress(ipaddress.ip_address(host))
        except ValueError:
            alt = x509.DNSName(host)
        builder = (builder.add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
                   .add_extension(x509.SubjectAlternativeName([alt]), critical=False)
                   .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH,
                                                         ExtendedKeyUsageOID.CLIENT_AUTH]), critical=False))
    return builder.sign(signer_key, hashes.SHA256())


def _write(out: Path, stem: str, key, cert) -> Path:
    from cryptography.hazmat.primitives import serialization

    key_path = out / f"{stem}.key"
    fd = os.open(key_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                  serialization.NoEncryption()))
    cert_path = out / f"{stem}.pem"
    cert_path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    return cert_path


# ---- the living map's updates -------------------------------------------------------------------

def with_map_updates(acl: dict, site: str, cam_ids: list[int]) -> dict:
    """`acl` (access_control's) with the rules of the map updates (network/living.py): every member
    of the site may subscribe to `cam/*/map` and send there, and a session takes a publication on
    `cam/I/map` only from camera I's certificate."""
    base = f"discmahn/{site}"
    rules = [{"id": "maps-send", "permission": "allow", "flows": ["egress"], "messages": ["put", "declare_subscriber"],
              "key_exprs": [f"{base}/cam/*/map"]},
             {"id": "maps-hear", "permission": "allow", "flows": ["ingress"], "messages": ["declare_subscriber"],
              "key_exprs": [f"{base}/cam/*/map"]}]
    policies = [{"id": "maps", "rules": ["maps-send", "maps-hear"], "subjects": ["site"]}]
    for i in cam_ids:
        rules.append({"id": f"map-{i}", "permission": "allow", "flows": ["ingress"], "messages": ["put"],
                      "key_exprs": [f"{base}/cam/{i}/map"]})
        policies.append({"id": f"map-{i}", "rules": [f"map-{i}"], "subjects": [f"cam-{i}"]})
    return {**acl, "rules": acl["rules"] + rules, "policies": acl["policies"] + policies}
