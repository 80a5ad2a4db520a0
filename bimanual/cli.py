"""What every command-line entry point does the same way.

* `setup_process()` runs once, before numpy, MuJoCo, torch or OpenGL is imported: the CPU
  numerics are pinned (`bimanual.cpu_numerics`), rendering is headless (EGL) unless `MUJOCO_GL` says otherwise, wandb stays offline, and third-party
  loggers keep their start-up chatter to themselves.
* `hydra_entry(config_dir, ...)` turns a Hydra task function into a command: `-h/--help` prints
  the entry point's own help (its examples, its choices and its settings, from its docstring
  and its config file), and a missing mandatory value, a mistyped key or option, or a setting
  that `check` rejects ends the command with one line on stderr and exit status 2, before Hydra
  creates any folder. Errors raised while the task runs (`ValueError`) end the same way.
* `ArgParser`: argparse with the same one-line errors, for the tools that take paths.
"""
from __future__ import annotations

import argparse
import difflib
import logging
import os
import re
import sys
from pathlib import Path
from typing import Callable

EXIT_USAGE = 2  # a command used wrongly (argparse's and Hydra's convention)
QUIET_LOGGERS = ("OpenGL", "OpenGL.acceleratesupport", "absl", "matplotlib", "PIL")


def setup_process() -> None:
    """Pinned CPU numerics (`bimanual.cpu_numerics`), headless rendering, offline wandb, quiet
    third-party logging."""
    from bimanual import cpu_numerics

    cpu_numerics.pin()
    os.environ.setdefault("MUJOCO_GL", "egl")
    if os.environ["MUJOCO_GL"] == "egl":
        os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    os.environ.setdefault("WANDB_MODE", "offline")
    os.environ.setdefault("WANDB_SILENT", "true")
    for name in QUIET_LOGGERS:
        logging.getLogger(name).setLevel(logging.WARNING)


def register_resolvers() -> None:
    """The resolvers train.py's config uses to name run directories (`${suffix:...}`)."""
    from omegaconf import OmegaConf

    OmegaConf.register_new_resolver("suffix", lambda s: f"_{s}" if s else "", replace=True)


class UsageError(SystemExit):
    """Ends a command with exit status 2; its text is the one line printed."""

    def __init__(self, message: str):
        super().__init__(EXIT_USAGE)
        self.message = message

    def __str__(self) -> str:
        return self.message


def fail(message: str) -> None:
    """One line on stderr, exit status 2."""
    line = f"error: {' '.join(str(message).split())}"
    print(line, file=sys.stderr)
    raise UsageError(line)


# ------------------------------------------------------------------ reading a config file
LINE = re.compile(r"^(?P<indent> *)(?P<key>[A-Za-z_][\w]*):(?P<value>[^#]*?)\s*(#\s*(?P<doc>.*))?$")


def settings(config_file: Path) -> list[tuple[str, str, str]]:
    """(dotted key, value, its comment) of every plain setting of a config file, in file
    order: the text a user reads, comments included (which yaml parsing drops)."""
    rows, stack = [], []
    for line in config_file.read_text().splitlines():
        m = LINE.match(line)
        if not m or line.lstrip().startswith("-"):
            continue
        depth = len(m["indent"]) // 2
        stack = stack[:depth] + [m["key"]]
        if stack[0] in ("defaults", "hydra"):
            continue
        value = m["value"].strip()
        if value:
            rows.append((".".join(stack), value, (m["doc"] or "").strip()))
    return rows


def required_keys(config_file: Path) -> dict[str, str]:
    """Settings whose value is `???` (mandatory), with their comment."""
    return {k: doc for k, v, doc in settings(config_file) if v == "???"}


def group_choices(config_dir: Path) -> dict[str, list[str]]:
    """The config groups a user chooses from (a folder of YAML files directly under the
    config directory, and `hydra/launcher`), with their options. Folders nested inside a
    group (`budget/paper/`) are parts of that group's options, not choices."""
    groups = {}
    for d in sorted(p for p in config_dir.iterdir() if p.is_dir()):
        if d.name == "hydra":
            d, name = d / "launcher", "hydra/launcher"
        else:
            name = d.name
        groups[name] = sorted(p.stem for p in d.glob("*.yaml"))
    return groups


def default_choices(config_file: Path) -> dict[str, tuple[str, str]]:
    """group -> (default option, comment) from the primary config's defaults list."""
    out = {}
    for line in config_file.read_text().splitlines():
        m = re.match(r"^\s*-\s*(?:override\s+)?([\w/]+):\s*([^#\s]+)\s*(?:#\s*(.*))?$", line)
        if m:
            out[m[1]] = (m[2], (m[3] or "").strip())
    return out


# ------------------------------------------------------------------------------- help
GROUP_NOTES = {"hydra/launcher": "with -m: where the jobs run (processes, parallel, Slurm)"}


def columns(left: str, note: str, width: int, gap: int = 1) -> list[str]:
    """`left` then `note` wrapped at word boundaries into the lines' remaining width, each
    continuation line indented under the note's first word (nothing is cut off)."""
    import textwrap

    if not note:
        return [left.rstrip()]
    start = len(left) + gap
    room = max(width - start, 20)
    wrapped = textwrap.wrap(note, room) or [""]
    return [left + " " * gap + wrapped[0]] + [" " * start + w for w in wrapped[1:]]


def help_text(prog: str, doc: str, config_dir: Path, config_name: str,
              groups: bool = True, hydra: bool = True, width: int = 100) -> str:
    """Usage, the docstring's first paragraph and examples, the groups and the settings."""
    config_file = config_dir / f"{config_name}.yaml"
    paragraphs = [p.strip("\n") for p in (doc or "").split("\n\n")]
    lines = [f"usage: {prog} [key=value ...]", "", paragraphs[0].strip() if paragraphs else ""]
    examples = [ln.strip() for ln in (doc or "").splitlines() if ln.strip().startswith("python ")]
    if examples:
        lines += ["", "examples:"] + [f"  {e}" for e in examples]
    if groups:
        defaults = default_choices(config_file)
        lines += ["", "choices (group=option; * the default):"]
        for name, options in group_choices(config_dir).items():
            default, note = defaults.get(name, ("", ""))
            shown = "|".join(o + "*" * (o == default) for o in options) or "<name>"
            note = note or GROUP_NOTES.get(name, "")
            if len(shown) > 44:  # a long list of options: its note on the next line
                lines.append(f"  {name:<15} {shown}")
                lines += columns(" " * 62, note, width)
            else:
                lines += columns(f"  {name:<15} {shown:<44}", note, width)
    lines += ["", "settings (key=value" + ("; a group's keys too: algo.lr=1e-3" if groups else "") + "):"]
    nested: dict[str, list[str]] = {}
    for key, value, note in settings(config_file):
        top, _, rest = key.partition(".")
        if rest:
            nested.setdefault(top, []).append(rest.split(".")[0])
            continue
        lines += columns(f"  {key}={value}".ljust(27), note, width)
    for top, keys in nested.items():
        lines += columns(f"  {top}.<key>:", ", ".join(dict.fromkeys(keys)), width)
    if hydra:
        lines += ["", f"`{prog} --cfg job` prints every resolved value; --hydra-help: Hydra's flags."]
    return "\n".join(lines)


# ------------------------------------------------------------------ one-line config errors
def flat_keys(cfg) -> list[str]:
    from omegaconf import OmegaConf

    out = []

    def walk(node, prefix):
        for k in node.keys() if OmegaConf.is_dict(node) else []:
            key = f"{prefix}{k}"
            out.append(key)
            child = node._get_node(k)
            if OmegaConf.is_dict(child):
                walk(child, key + ".")

    walk(cfg, "")
    return out


def closest(word: str, candidates, prefix: str = "") -> str:
    """' (did you mean <prefix><match>?)' for the nearest candidate, or ''."""
    match = difflib.get_close_matches(word, list(candidates), n=1, cutoff=0.6)
    return f" (did you mean {prefix}{match[0]}?)" if match else ""


def explain(err: Exception, config_dir: Path, config_name: str, choices: list[str]) -> str:
    """Hydra's composition error as one sentence, with the closest valid key or option."""
    text = str(err)
    cause = err.__cause__ or err.__context__
    m = re.search(r"Could not find '([\w/]+)/([^']+)'", text)
    if m:
        group, option = m[1], m[2]
        options = re.findall(r"^\t(\S+)$", text, re.M) or group_choices(config_dir).get(group, [])
        return (f"{group}={option} is not an option{closest(option, options, group + '=')}; "
                f"valid: {', '.join(options)}")
    m = re.search(r"Could not (?:override|append to) '([^']+)'", text)
    if m:
        key = m[1]
        if re.search(r"No match in the defaults list", text):
            return f"{key} is not a config group of this command; see --help"
        known = valid_keys(config_dir, config_name, choices)
        return f"{key} is not a setting{closest(key, known)}; see --help for the settings"
    first = next((ln for ln in text.splitlines() if ln.strip()), text)
    extra = f": {str(cause).splitlines()[0]}" if cause and str(cause).strip() else ""
    return f"{first}{extra}"


def valid_keys(config_dir: Path, config_name: str, choices: list[str]) -> list[str]:
    """Every key of the config composed with the group choices given (an algorithm's keys
    depend on `algo=`), plus the group names."""
    from hydra import compose, initialize_config_dir

    keys = list(group_choices(config_dir))
    try:
        with initialize_config_dir(config_dir=str(config_dir), version_base=None):
            keys += flat_keys(compose(config_name=config_name, overrides=choices))
    except Exception:  # noqa: BLE001 - no suggestion is better than a second error
        pass
    return keys


def is_choice(override: str, config_dir: Path) -> bool:
    key = override.split("=", 1)[0].lstrip("+~")
    return key in group_choices(config_dir) or (config_dir / key).is_dir()


def precheck(config_dir: Path, config_name: str, overrides: list[str],
             check: Callable | None):
    """Compose what Hydra will compose and run `check` on it; any error is one line and exit
    status 2, before Hydra makes a run folder. Returns the composed config."""
    from hydra import compose, initialize_config_dir

    plain = [o for o in overrides if not o.lstrip("+~").startswith("hydra")]
    try:
        with initialize_config_dir(config_dir=str(config_dir), version_base=None):
            cfg = compose(config_name=config_name, overrides=plain)
    except Exception as err:  # noqa: BLE001 - Hydra's composition and parse errors
        fail(explain(err, config_dir, config_name, [o for o in plain if is_choice(o, config_dir)]))
    if check is not None:
        try:
            check(cfg)
        except ValueError as err:
            fail(str(err))
    return cfg


VALUE_FLAGS = {"--cfg", "-c", "--package", "-p", "--config-name", "-cn", "--config-path", "-cp",
               "--config-dir", "-cd", "--experimental-rerun", "--info", "-i"}
# a sweep's values, another primary config, or Hydra's own output: Hydra checks those itself
SKIP_PRECHECK = {"-m", "--multirun", "--info", "-i", "--shell-completion", "-sc", "--config-name",
                 "-cn", "--config-path", "-cp", "--config-dir", "-cd", "--experimental-rerun"}


def quote_value(arg: str) -> str:
    """`key=value` with the value quoted for Hydra's override grammar when it holds '=' (a
    variant's run directory is named after its overrides, `..._scene=realistic`): unquoted,
    Hydra refuses it. Anything else is returned as it is."""
    key, sep, value = arg.partition("=")
    if arg.startswith("-") or not sep or "=" not in value or value[:1] in ("'", '"'):
        return arg
    # in a quoted value a backslash is literal unless it comes before a quote or the end
    value = re.sub(r"(\\*)('|$)", lambda m: m[1] * 2 + ("\\'" if m[2] else ""), value)
    return f"{key}='{value}'"


def split_argv(argv: list[str]) -> tuple[list[str], list[str]]:
    """(Hydra's flags, the key=value overrides) of a command line."""
    flags, overrides, i = [], [], 0
    while i < len(argv):
        a = argv[i]
        if a.startswith("-"):
            flags.append(a.split("=", 1)[0])
            if a in VALUE_FLAGS and a not in ("--info", "-i") and i + 1 < len(argv):
                i += 1
            elif a in ("--info", "-i") and i + 1 < len(argv) and "=" not in argv[i + 1]:
                i += 1
        else:
            overrides.append(a)
        i += 1
    return flags, overrides


def hydra_entry(config_dir: Path, prog: str, doc: str, config_name: str = "config",
                check: Callable | None = None, groups: bool = False):
    """Decorator: the task function of one entry point, run by Hydra from `config_dir`."""
    import hydra

    config_file = Path(config_dir) / f"{config_name}.yaml"

    def wrap(task: Callable):
        hydra_task = hydra.main(config_path=str(config_dir), config_name=config_name,
                                version_base=None)(task)

        def entry():
            sys.argv[1:] = argv = [quote_value(a) for a in sys.argv[1:]]  # Hydra reads sys.argv
            if any(a in ("-h", "--help") for a in argv):
                print(help_text(prog, doc, Path(config_dir), config_name, groups=groups))
                sys.exit(0)
            flags, overrides = split_argv(argv)
            check_required(config_file, overrides, prog)
            if not (SKIP_PRECHECK & set(flags)):
                precheck(Path(config_dir), config_name, overrides, check)
            try:
                return hydra_task()
            finally:  # a multirun whose job failed skips Hydra's end callback: its table here
                from bimanual import multirun

                multirun.flush()

        entry.__doc__ = task.__doc__
        return entry

    return wrap


def compose_args(config_dir: Path, prog: str, doc: str, argv: list[str] | None = None,
                 config_name: str = "config", check: Callable | None = None):
    """The config of a command that runs without Hydra's job machinery (no output folder, no
    logging set-up): `key=value` arguments with the same help and one-line errors."""
    argv = [quote_value(a) for a in (sys.argv[1:] if argv is None else argv)]
    config_dir = Path(config_dir)
    if any(a in ("-h", "--help") for a in argv):
        print(help_text(prog, doc, config_dir, config_name, groups=False, hydra=False))
        sys.exit(0)
    if any(a.startswith("-") for a in argv):
        fail(f"{prog} takes key=value settings only: {next(a for a in argv if a.startswith('-'))} "
             f"(see --help)")
    check_required(config_dir / f"{config_name}.yaml", argv, prog)
    return precheck(config_dir, config_name, argv, check)  # composed once, checked


def check_required(config_file: Path, overrides: list[str], prog: str) -> None:
    for key, note in required_keys(config_file).items():
        if not any(o.split("=", 1)[0].lstrip("+") == key for o in overrides):
            fail(f"{prog} needs {key}=<value>{': ' + note if note else ''} (see --help)")


def run_task(task: Callable, cfg):
    """A task's body: its `ValueError`s (settings that cannot work) are one line, status 2."""
    try:
        return task(cfg)
    except ValueError as err:
        fail(str(err))


class ArgParser(argparse.ArgumentParser):
    """argparse whose usage errors are one line (and exit status 2)."""

    def error(self, message: str):
        fail(f"{self.prog}: {message} (see --help)")
