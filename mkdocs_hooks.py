"""MkDocs hooks of the documentation site (mkdocs.yml ``hooks:``).

The command-line reference is written at build time from the argparse definitions the
command itself parses with (``dsmc_codegen.cli.main._parser``), so that it cannot go stale: a
page holding the marker ``<!-- cli-reference -->`` gets one section per parser (the usage, the
description, and a table of every flag by group with its help text as ``--help`` shows it).
The configuration reference gets the text of ``dsmc-codegen --example-config`` the same way
(marker ``<!-- example-config -->``).
"""

from __future__ import annotations

import argparse

MARKER = "<!-- cli-reference -->"
CONFIG_MARKER = "<!-- example-config -->"


def _cell(text: str) -> str:
    return " ".join(text.split()).replace("|", "\\|")


def _flag(action: argparse.Action) -> str:
    if not action.option_strings:
        return f"`{action.metavar or action.dest}`"
    names = ", ".join(f"`{o}`" for o in action.option_strings)
    if action.nargs == 0:
        return names
    metavar = action.metavar or (("{" + ",".join(map(str, action.choices)) + "}") if action.choices
                                 else action.dest.upper())
    return f"{names} `{metavar}`"


def _section(title: str, parser: argparse.ArgumentParser) -> list[str]:
    fmt = parser._get_formatter()
    out = [f"## `{title}`", "", "```text", parser.format_usage().strip(), "```", ""]
    if parser.description:
        out += [_cell(parser.description), ""]
    for sub in parser._actions:
        if isinstance(sub, argparse._SubParsersAction):
            out += ["**subcommands**", "", "| subcommand | what it does |", "|---|---|"]
            out += [f"| `{c.dest}` | {_cell(c.help or '')} |" for c in sub._choices_actions] + [""]
    for group in parser._action_groups:
        actions = [a for a in group._group_actions if a.help != argparse.SUPPRESS
                   and not isinstance(a, argparse._SubParsersAction)]
        if not actions:
            continue
        heading = group.title if group.title not in ("options", "optional arguments") else "options"
        out += [f"**{_cell(heading)}**", ""]
        if group.description:
            out += [_cell(group.description), ""]
        out += ["| flag | what it does |", "|---|---|"]
        for a in actions:
            help_text = fmt._expand_help(a) if a.help else ""
            out.append(f"| {_flag(a)} | {_cell(help_text)} |")
        out.append("")
    if parser.epilog:
        out += [_cell(parser.epilog), ""]
    return out


def cli_reference() -> str:
    from dsmc_codegen.cli.main import _parser

    top = _parser()
    lines = _section("dsmc-codegen", top)
    for name, sub in top.subcommands.items():
        lines += _section(f"dsmc-codegen {name}", sub)
    return "\n".join(lines)


def example_config() -> str:
    from dsmc_codegen.render.resources import example_config as text

    return "```toml\n" + text().rstrip("\n") + "\n```"


def on_page_markdown(markdown: str, page, config, files) -> str:
    if MARKER in markdown:
        markdown = markdown.replace(MARKER, cli_reference())
    if CONFIG_MARKER in markdown:
        markdown = markdown.replace(CONFIG_MARKER, example_config())
    return markdown
