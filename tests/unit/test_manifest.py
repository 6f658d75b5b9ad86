"""The manifest types, their rendering (JSON, README tables, the router's access control) and
the checked-in files rendered from them. That the manifests match what the services really
declare is tests/integration/test_manifest_live.py."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import zenoh

from cli import manifests as files
from schemas.camera import Frame
from schemas.interaction import RobotCommand
from schemas.pointer import PointedPoint
from schemas.registry import BY_NAME
from services.runtime.manifest import (
    Declared,
    KeyUse,
    Manifest,
    Policy,
    action_server,
    document,
    readme_table,
)
from settings import load_settings
from tests.helpers.paths import ROOT

ALL = files.all_manifests()


def test_key_uses_refuse_what_cannot_be_declared() -> None:
    bad = [
        dict(role="publish", template="deixis/{cell}/x/{camera}"),  # unknown placeholder
        dict(role="publish", template="other/{cell}/x"),  # not under deixis/{cell}
        dict(role="publish", template="deixis/{cell}/a b"),  # not a chunk
        dict(role="publish", template="deixis/{cell}/x", policy=Policy.FIFO, queue=4),
        dict(role="subscribe", template="deixis/{cell}/x", policy=Policy.LATEST, queue=8),
        dict(role="subscribe", template="deixis/{cell}/x", policy=Policy.FIFO),
        dict(role="subscribe", template="deixis/{cell}/x", exclusive=True),
        dict(role="listen", template="deixis/{cell}/x"),
    ]
    for kwargs in bad:
        with pytest.raises(ValueError):
            KeyUse(**kwargs)  # type: ignore[arg-type]
    use = KeyUse("publish", "deixis/{cell}/x")
    with pytest.raises(ValueError, match="twice"):
        Manifest("s", "", (use, use))


def test_a_declaration_matches_its_use_by_role_key_message_and_queue() -> None:
    hand = KeyUse("subscribe", "deixis/{cell}/pointer/{cam}/{hand}", PointedPoint, Policy.LATEST, 1)
    ok = Declared("subscribe", "deixis/demo/pointer/cam0/right", "PointedPoint", Policy.LATEST, 1)
    assert hand.matches(ok, "demo")
    assert hand.matches(ok)  # any cell
    assert not hand.matches(ok, "other")
    for wrong in (
        Declared("subscribe", "deixis/demo/pointer/cam0/projection", None, Policy.LATEST, 1),
        Declared("subscribe", "deixis/demo/pointer/cam0/right/deixis", None, Policy.LATEST, 1),
        Declared("subscribe", "deixis/demo/pointer/cam0/right", "Frame", Policy.LATEST, 1),
        Declared("subscribe", "deixis/demo/pointer/cam0/right", None, Policy.FIFO, 1),
        Declared("subscribe", "deixis/demo/pointer/cam0/right", None),  # a callback
        Declared("publish", "deixis/demo/pointer/cam0/right"),
    ):
        assert not hand.matches(wrong, "demo"), wrong
    assert hand.key_expr == "deixis/*/pointer/*/*"
    # `*` in a template is a literal wildcard of the declared key expression.
    probe = KeyUse("query_tokens", "deixis/{cell}/snap/{strategy}/_action/alive/*")
    assert probe.matches(Declared("query_tokens", "deixis/demo/snap/a/_action/alive/*"), "demo")
    assert not probe.matches(Declared("query_tokens", "deixis/demo/snap/a/_action/alive/x"))


def test_a_queue_size_can_come_from_the_settings() -> None:
    use = KeyUse(
        "subscribe", "deixis/{cell}/camera/{cam}/frame", Frame, Policy.FIFO, "pointer.frame_ring"
    )
    settings = load_settings(None, ["pointer.frame_ring=12"], environ={})
    d = Declared("subscribe", "deixis/demo/camera/cam0/frame", "Frame", Policy.FIFO, 12)
    assert use.queue_size(settings) == 12
    assert use.matches(d, "demo", settings)
    assert not use.matches(d, "demo", load_settings(None, [], environ={}))  # 30 by default
    assert use.matches(d, "demo")  # without settings the size is not known


def test_declarations_round_trip_through_their_log_text() -> None:
    for d in (
        Declared("subscribe", "deixis/demo/workspace", "Workspace", Policy.FIFO, 16),
        Declared("token", "deixis/demo/@alive/pose/host-1"),
    ):
        assert Declared.from_text(d.to_text()) == d


def test_every_manifest_is_well_formed() -> None:
    names = [m.service for m in ALL]
    assert len(names) == len(set(names))
    assert {"camera", "pose", "pointer", "snap", "orchestrator"} <= set(names)
    for m in ALL:
        for u in m.uses:
            for cls in (u.message, u.request, u.inner):
                assert cls is None or BY_NAME[cls.schema_name] is cls, (m.service, u)
            if u.role in ("publish", "subscribe", "query", "serve") and u.message is None:
                assert u.encoding, f"{m.service}: {u.role} {u.template} names no payload"
        if m.kind == "service":
            roles = {(u.role, u.template) for u in m.uses}
            assert ("publish", "deixis/{cell}/status/{service}") in roles
            assert ("token", "deixis/{cell}/@alive/{service}/{instance}") in roles


def test_the_json_document_names_every_payload_encoding() -> None:
    doc = json.loads(files.render_manifest())
    assert doc == json.loads(json.dumps(document(ALL)))
    by_service = {s["service"]: s for s in doc["services"]}
    frame = next(
        u for u in by_service["camera"]["uses"] if u["key"] == "deixis/{cell}/camera/{cam}/frame"
    )
    assert frame["encoding"] == "application/msgpack;deixis.Frame/1"
    assert frame["key_expr"] == "deixis/*/camera/*/frame"
    goal = next(u for u in by_service["snap"]["uses"] if u["key"].endswith("send_goal"))
    assert (goal["role"], goal["request"], goal["message"], goal["inner"]) == (
        "serve",
        "GoalRequest",
        "GoalResponse",
        "SelectionGoal",
    )
    assert by_service["orchestrator"]["acl_user"] == "orchestrator"
    assert by_service["say"]["kind"] == "tool"


def test_the_readme_table_has_a_row_per_use() -> None:
    m = Manifest(
        "x",
        "",
        (
            KeyUse("subscribe", "deixis/{cell}/camera/{cam}/frame", Frame, Policy.LATEST, 1),
            KeyUse("publish", "deixis/{cell}/robot/command", RobotCommand, exclusive=True),
            *action_server("deixis/{cell}/x", Frame, Frame, Frame, when="always"),
        ),
        acl_user="boss",
    )
    lines = readme_table(m).splitlines()
    assert len(lines) == 2 + len(m.uses)
    assert lines[2] == "| subscribe | `deixis/{cell}/camera/{cam}/frame` | Frame | latest |  |"
    assert "only user `boss` may put" in lines[3]
    assert "| GoalRequest → GoalResponse (Frame) |" in lines[4] and "when always" in lines[4]


def test_the_access_control_lets_each_user_put_only_what_the_manifests_publish() -> None:
    verbatim, shared, exclusive = files.acl_rules(ALL)
    assert verbatim == ["deixis/*/@alive/**"]
    assert exclusive == {"orchestrator": ["deixis/*/robot/command"]}
    published = {u.key_expr for m in ALL for u in m.uses if u.role == "publish"}
    assert set(shared) == published - {"deixis/*/robot/command"}
    # Zenoh's own JSON5 parser: the file is what the router reads.
    conf = zenoh.Config.from_json5(files.render_router_acl(ALL))
    acl = json.loads(conf.get_json("access_control"))
    rules = {r["id"]: r for r in acl["rules"]}
    assert rules["publish data"]["key_exprs"] == shared
    assert rules["only orchestrator"]["key_exprs"] == ["deixis/*/robot/command"]
    assert {s["id"] for s in acl["subjects"]} == {"cell", "orchestrator"}
    policies = [(p["rules"], p["subjects"]) for p in acl["policies"]]
    assert policies == [
        (["serve", "publish data", "receive", "ros 2 graph"], ["cell", "orchestrator"]),
        (["only orchestrator"], ["orchestrator"]),
    ]
    assert rules["ros 2 graph"]["key_exprs"] == ["0/**", "@ros2_lv/0/**"]


def test_an_exclusive_key_published_by_another_manifest_is_refused() -> None:
    boss = Manifest(
        "boss",
        "",
        (KeyUse("publish", "deixis/{cell}/robot/command", exclusive=True),),
        acl_user="b",
    )
    rival = Manifest("rival", "", (KeyUse("publish", "deixis/{cell}/robot/command"),))
    with pytest.raises(ValueError, match="only user 'b'"):
        files.acl_rules([boss, rival])
    wide = Manifest("wide", "", (KeyUse("publish", "deixis/{cell}/robot/{cam}"),))
    with pytest.raises(ValueError, match="covers it"):
        files.acl_rules([boss, wide])


def test_every_acl_user_has_credentials_and_a_client_config() -> None:
    users = {
        line.split(":", 1)[0] for line in (files.ACL_DIR / "credentials.txt").read_text().split()
    }
    configs = {
        json.loads(zenoh.Config.from_file(str(p)).get_json("transport/auth/usrpwd/user"))
        for p in files.ACL_DIR.glob("*.json5")
        if p.name not in files.ACL_NAMES and not p.name.endswith("-tls.json5")
    }
    assert {m.acl_user for m in ALL} <= users & configs


def test_a_readme_without_the_markers_is_an_error() -> None:
    with pytest.raises(ValueError, match="no key table markers"):
        files.render_readme("# x\n", ALL[0], "services/x/README.md")


def test_checked_in_manifest_acl_and_readme_tables_are_current() -> None:
    assert files.stale_manifest() == [], "run `deixis schema` and commit schemas/manifest.json"
    assert files.stale_acl() == [], "run `deixis schema` and commit deploy/zenoh/acl/router.json5"
    assert files.stale_readmes() == [], "run `deixis schema` and commit the READMEs"


def test_the_top_readme_key_table_lists_the_manifests_keys() -> None:
    """README.md's table folds each action's keys into `.../_action/...`."""
    text = (ROOT / "README.md").read_text()
    section = text.split("## Key expressions", 1)[1].split("\n## ", 1)[0]
    rows = re.findall(r"^\| `(deixis/[^`]+)` \| ([^|]+) \|", section, re.M)
    table = {key: message.strip() for key, message in rows}

    def folded(template: str) -> str:
        return (
            template.split("/_action/")[0] + "/_action/..." if "/_action/" in template else template
        )

    templates = {folded(u.template) for m in ALL for u in m.uses}
    assert set(table) == templates
    for key, message in table.items():
        named = {
            u.message.schema_name
            for m in ALL
            for u in m.uses
            if u.template == key and u.message is not None
        }
        if message in BY_NAME:
            assert named == {message}, key


def test_schema_check_names_a_readme_that_lost_its_table(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from cli.schema_cmd import run_schema

    for path in files.readme_sources():
        copy = tmp_path / "services" / path.relative_to(files.SERVICES_DIR)
        copy.parent.mkdir(parents=True)
        copy.write_text(path.read_text())
    monkeypatch.setattr(files, "SERVICES_DIR", tmp_path / "services")
    assert run_schema(None, check=True) == 0
    pose = tmp_path / "services" / "pose" / "README.md"
    pose.write_text(pose.read_text().replace(files.END, ""))
    capsys.readouterr()
    assert run_schema(None, check=True) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "deixis schema: services/pose/README.md has no key table markers "
        f"({files.END} and its opening comment)"
    ]
