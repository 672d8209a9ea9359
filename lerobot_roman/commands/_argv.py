"""One way to spell a ``lerobot-roman <command> ...`` line, shared by the commands' ``argv`` builders."""

from __future__ import annotations

import argparse
import dataclasses
from collections.abc import Iterable, Mapping

FLAGS = {"policy_path": "--policy.path"}  # dests whose flag is not --<dest with - for _>, in every command


def _value(v) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def command_argv(command: str, opts: Mapping, *, flags: Mapping[str, str] | None = None,
                 repeat: Iterable[str] = (), positional: Iterable[str] = ()) -> list[str]:
    """``["lerobot-roman", command, ...]`` with ``opts`` as options, in the order given.

    Each key of ``opts`` is an option's argparse ``dest``; its flag is ``--<dest with - for _>`` unless ``flags``
    (or :data:`FLAGS`) names another. Values: ``None``, ``False`` or an empty sequence leave the option out;
    ``True`` writes the bare flag; a list or tuple writes the flag once followed by its values (``nargs``), or the
    flag once per value for the keys in ``repeat`` (``action="append"``); floats are written ``:g`` (``0.5``, ``1``),
    everything else with
    ``str``. A flag with a dot (LeRobot's ``--policy.path``) is written ``--policy.path=VALUE``. Keys in
    ``positional`` are written as bare values where they stand.
    """
    flags, repeat, positional = {**FLAGS, **(flags or {})}, set(repeat), set(positional)
    out = ["lerobot-roman", command]
    for key, v in opts.items():
        if v is None or v is False or (isinstance(v, (list, tuple)) and not v):
            continue
        if key in positional:
            out += [_value(x) for x in v] if isinstance(v, (list, tuple)) else [_value(v)]
            continue
        flag = flags.get(key, "--" + key.replace("_", "-"))
        if v is True:
            out.append(flag)
            continue
        values = [_value(x) for x in v] if isinstance(v, (list, tuple)) else [_value(v)]
        if "." in flag:
            out += [f"{flag}={x}" for x in values]
        elif key in repeat:
            for x in values:
                out += [flag, x]
        else:
            out += [flag, *values]
    return out


def add_config_options(parser: argparse.ArgumentParser, cls) -> None:
    """One ``--<field with - for _>`` option per field of the dataclass ``cls``, typed and defaulted by its
    default value (the help shows it)."""
    d = cls()
    for f in dataclasses.fields(cls):
        v = getattr(d, f.name)
        if isinstance(v, bool):  # a switch: --name / --no-name (argparse's bool("false") would be True)
            parser.add_argument(f"--{f.name.replace('_', '-')}", dest=f.name, action=argparse.BooleanOptionalAction,
                                default=v, help=f"(default {v})")
            continue
        parser.add_argument(f"--{f.name.replace('_', '-')}", dest=f.name, type=type(v), default=v,
                            help=f"(default {v})")


def config_from_args(cls, args: argparse.Namespace):
    """The dataclass ``cls`` from the parsed options named like its fields (the others ignored)."""
    fields = {f.name for f in dataclasses.fields(cls)}
    return cls(**{k: v for k, v in vars(args).items() if k in fields})
