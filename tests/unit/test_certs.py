"""`deixis certs`: what the certificates say (CN, SANs, issuer, usages, validity), that a second
run reuses the CA, that bad input stops with a message, and the one-line hint without the extra."""

from __future__ import annotations

import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from cryptography import x509
from cryptography.x509.oid import ExtendedKeyUsageOID

from cli import certs
from cli.certs_cmd import default_clients
from cli.main import main
from tests.helpers.paths import ROOT


def _cert(path: Path) -> x509.Certificate:
    return x509.load_pem_x509_certificate(path.read_bytes())


def test_the_cell_ca_signs_a_router_and_one_client_per_service(tmp_path: Path) -> None:
    assert main(["certs", "--out", str(tmp_path), "--router-host", "10.0.0.5"]) == 0
    ca = _cert(tmp_path / "ca.pem")
    assert ca.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
    router = _cert(tmp_path / "router.pem")
    router.verify_directly_issued_by(ca)
    sans = router.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert "localhost" in sans.get_values_for_type(x509.DNSName)
    ips = {str(ip) for ip in sans.get_values_for_type(x509.IPAddress)}
    assert {"127.0.0.1", "10.0.0.5"} <= ips
    usage = router.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value
    assert ExtendedKeyUsageOID.SERVER_AUTH in usage
    names = default_clients()
    assert "orchestrator" in names and "pointer" in names
    for name in names:
        leaf = _cert(tmp_path / f"{name}.pem")
        leaf.verify_directly_issued_by(ca)
        assert certs.common_name((tmp_path / f"{name}.pem").read_bytes()) == name
        usage = leaf.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value
        assert ExtendedKeyUsageOID.CLIENT_AUTH in usage
        assert ExtendedKeyUsageOID.SERVER_AUTH not in usage
        assert (tmp_path / f"{name}.key").stat().st_mode & 0o077 == 0
    assert (tmp_path / "trust.pem").read_bytes() == (tmp_path / "ca.pem").read_bytes()


def test_a_second_run_renews_leaves_under_the_same_ca_and_new_ca_replaces_it(
    tmp_path: Path,
) -> None:
    assert main(["certs", "--out", str(tmp_path), "--client", "pc1", "--days", "30"]) == 0
    first_ca, first_leaf = _cert(tmp_path / "ca.pem"), _cert(tmp_path / "pc1.pem")
    assert main(["certs", "--out", str(tmp_path), "--client", "pc1"]) == 0
    assert _cert(tmp_path / "ca.pem") == first_ca
    renewed = _cert(tmp_path / "pc1.pem")
    assert renewed.serial_number != first_leaf.serial_number
    renewed.verify_directly_issued_by(first_ca)
    assert not (tmp_path / "orchestrator.pem").exists()  # --client replaces the default list
    old = tmp_path / "old-ca.pem"
    old.write_bytes((tmp_path / "ca.pem").read_bytes())
    args = ["certs", "--out", str(tmp_path), "--client", "pc1", "--new-ca", "--trust", str(old)]
    assert main(args) == 0
    assert _cert(tmp_path / "ca.pem") != first_ca
    bundle = (tmp_path / "trust.pem").read_bytes()
    assert x509.load_pem_x509_certificates(bundle)[1] == first_ca


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (["--days", "0"], "--days 0"),
        (["--client", "../etc/x"], "--client '../etc/x'"),
        (["--client", "router"], "own files"),
        (["--trust", "/nonexistent.pem"], "--trust /nonexistent.pem does not exist"),
    ],
)
def test_bad_input_stops_with_what_to_fix(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], says: str
) -> None:
    assert main(["certs", "--out", str(tmp_path), *args]) == 2
    assert says in capsys.readouterr().err


def test_a_ca_without_its_key_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["certs", "--out", str(tmp_path), "--client", "pc1"]) == 0
    (tmp_path / "ca.key").unlink()
    assert main(["certs", "--out", str(tmp_path), "--client", "pc1"]) == 2
    assert "--new-ca" in capsys.readouterr().err


def test_without_cryptography_deixis_certs_says_how_to_install_it(tmp_path: Path) -> None:
    hide = (
        "import importlib.util, sys\n"
        "real = importlib.util.find_spec\n"
        "importlib.util.find_spec = lambda n, *a: None if n == 'cryptography' else real(n, *a)\n"
        "from cli.main import main\n"
        f"sys.exit(main(['certs', '--out', {str(tmp_path)!r}]))\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", hide], cwd=ROOT, capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 2, result.stderr
    assert "pip install 'deixis[certs]'" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert not any(tmp_path.iterdir())


def test_the_certs_extra_is_cryptography_and_not_core() -> None:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text("utf-8"))["project"]
    extras = project["optional-dependencies"]
    assert [re.match(r"[a-z]+", r).group(0) for r in extras["certs"]] == ["cryptography"]  # type: ignore[union-attr]
    assert not any(r.startswith("cryptography") for r in project["dependencies"])
    assert any("certs" in req for req in extras["all"]), extras["all"]


def test_tls_settings_come_as_three_files_that_exist(tmp_path: Path) -> None:
    from services.runtime.session import build_config
    from settings import SettingsError, load_settings

    with pytest.raises(SettingsError, match="needs all three"):
        load_settings(overrides=[f"zenoh.tls_certificate={tmp_path / 'x.pem'}"])
    given = [
        f"zenoh.tls_root_ca={tmp_path / 'trust.pem'}",
        f"zenoh.tls_certificate={tmp_path / 'x.pem'}",
        f"zenoh.tls_private_key={tmp_path / 'x.key'}",
    ]
    settings = load_settings(overrides=given)
    with pytest.raises(SettingsError, match=r"zenoh\.tls_root_ca: .* does not exist"):
        build_config(settings.zenoh)
