"""How the ``jbox`` command line parses and explains itself: its parser class, help
formatter and the options every command shares.

- :class:`Parser`: an argparse parser whose errors are one line and exit 2 (an unknown
  command or choice names the nearest ones, as unknown scenario keys do);
- :class:`HelpFormatter`: help texts that show every default and read as plain text (the
  docstrings' reStructuredText roles and double backquotes taken out, :func:`plain`);
- :class:`VersionAction` (``--version``) and :func:`add_common` (``--debug``, ``-v``,
  ``-q``, ``--log``, before or after the command);
- :func:`print_report`: the end of a report command (its result as JSON or as text, a bad
  input as one line and exit 2).
"""

from __future__ import annotations

import argparse
import re
import sys

_SPHINX = [(re.compile(r":[a-z]+:`~?(?:[\w.]+\.)?([^`<]+?)`"), r"\1"),  # :func:`a.b` -> b
           (re.compile(r"``([^`]+)``"), r"\1")]


def plain(text: str) -> str:
    """Help text without reStructuredText markup (roles and double backquotes)."""
    for pat, rep in _SPHINX:
        text = pat.sub(rep, text)
    return text.replace("\\ ", "")


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows defaults (not None / False, not when the help names one) and plain text."""

    def _get_help_string(self, action):
        h = action.help or ""
        if action.default in (None, False, argparse.SUPPRESS) or "(default" in h \
                or "%(default)" in h or not action.option_strings:
            return h
        return h + " (default: %(default)s)"

    def _format_text(self, text):
        return super()._format_text(plain(text))

    def _expand_help(self, action):
        return plain(super()._expand_help(action))


class Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kw):
        kw.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kw)

    def error(self, message: str):  # one line, exit 2
        m = _INVALID_CHOICE.match(message)
        if m:  # an unknown command (or choice): the nearest names, as for scenario keys
            from plaiting.errors import nearest

            what = "unknown command" if m["arg"] == "command" else f"invalid {m['arg']}"
            hint = nearest(m["name"], re.findall(r"'([^']*)'", m["choices"]))
            sys.stderr.write(f"error: {what} '{m['name']}' ({self.prog}): {hint}\n")
            raise SystemExit(2)
        sys.stderr.write(f"error: {message} ({self.prog}): see '{self.prog} --help'\n")
        raise SystemExit(2)


# argparse's message for a value outside an argument's choices (the command included)
_INVALID_CHOICE = re.compile(r"argument (?P<arg>\S+): invalid choice: '(?P<name>.*)' "
                             r"\(choose from (?P<choices>.*)\)$")


class VersionAction(argparse.Action):
    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS,
                 help="print jbox's version, git commit and key libraries"):  # noqa: A002
        super().__init__(option_strings, dest, nargs=0, default=default, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        from plaiting.provenance import version_line

        print(version_line())
        parser.exit()


def add_common(p: argparse.ArgumentParser, top: bool) -> None:
    """--debug, -v, -q, --log on the top parser (defaults) and on every command (suppressed
    defaults, so a flag given before the command is not reset after it)."""
    d = {} if top else {"default": argparse.SUPPRESS}
    have = p._option_string_actions
    if "--debug" not in have:
        p.add_argument("--debug", action="store_true", help="show tracebacks",
                       **({"default": False} if top else d))
    if "-v" not in have:
        p.add_argument("-v", "--verbose", action="count", help="more messages (debug)",
                       **({"default": 0} if top else d))
    if "-q" not in have:  # one meaning everywhere: no command adds a -q or --quiet of its own
        p.add_argument("-q", "--quiet", action="store_true", dest="quiet",
                       help="warnings and errors only: no progress bar or summary",
                       **({"default": False} if top else d))
    if "--log" not in have:
        p.add_argument("--log", metavar="FILE", help="also write messages, timestamped, to "
                       "FILE (appended)", **({"default": None} if top else d))


__all__ = ["Parser", "HelpFormatter", "VersionAction", "add_common", "plain"]


def print_report(compute, render, as_json: bool, errors: tuple = (ValueError,)) -> int:
    """Run ``compute()`` and print its result: strict JSON with ``as_json``, else
    ``render(result)``; returns the exit status. One of ``errors`` raised by ``compute`` is a
    bad input: ``error: <it>`` on stderr, one line, exit 2, nothing printed on stdout."""
    import json

    from plaiting.jsonsafe import json_safe

    try:
        res = compute()
    except errors as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(json_safe(res), indent=1) if as_json else render(res))
    return 0
