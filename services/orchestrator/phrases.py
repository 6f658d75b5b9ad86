"""What the cell says back, in one place so a deployment can read (and later translate) it."""

from __future__ import annotations

from settings.orchestrator import TaskName


def doing(task: TaskName, name: str) -> str:
    if task == "pick":
        return f"Picking the {name}."
    if task == "place":
        return f"Placing it at {name}."
    return f"Handing you the {name}."


def which(group_name: str) -> str:
    return f"Which {group_name}? Point at it."


def not_caught() -> str:
    return "I did not catch that."


def lost(strategy: str) -> str:
    return f"The {strategy} strategy stopped responding."


def unavailable() -> str:
    return "I cannot select anything right now."


def disagree(heard: str, pointed: str) -> str:
    return f"I heard the {heard} but you pointed at the {pointed}. Please say it again."


def which_of(a: str, b: str) -> str:
    return f"Did you mean the {a} or the {b}?"


def gave_up() -> str:
    return "I still did not understand. Let's start again."
