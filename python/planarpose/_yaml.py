"""A small, strict YAML reader for calibration and board files, without PyYAML.

It reads the YAML that calibration tools write: OpenCV's FileStorage (``%YAML:1.0``,
``!!opencv-matrix`` mappings), ROS ``camera_info`` files, Kalibr camchains, board files. That is
block mappings and sequences by indentation, flow ``[...]`` / ``{...}`` collections (which may span
lines), plain, single- and double-quoted scalars, comments, directives and one document.

Written here rather than taken from PyYAML because a calibration file is untrusted input and
the guarantees matter more than coverage:

* anchors and aliases are refused (a 390-byte alias "bomb" expands to gigabytes in a general
  YAML loader once its lists are materialised);
* tags are refused except OpenCV's ``!!opencv-matrix`` / ``!!opencv-nd-matrix`` (no object
  construction, no ``!!binary`` or ``!!timestamp`` surprises);
* time is linear in the input (every character is scanned a bounded number of times) and
  nesting is capped, so no input can hang it or exhaust the stack;
* scalars resolve conservatively: decimal integers and floats (``1e-3``, ``.5``, ``.inf``,
  ``.nan``), ``true``/``false``, ``null``/``~``; anything else is a string (``1_0``, ``0x1F`` and
  ``yes`` stay strings, unlike YAML 1.1).

Block scalars (``|``, ``>``), multi-line plain or quoted scalars, complex keys and multiple
documents are refused with a message naming the line. Errors are :class:`YamlError` (a
``ValueError``) with the line number.
"""

from __future__ import annotations

import math
import re
from typing import Any, Dict, List, Optional, Tuple

#: Tags accepted (and dropped: the mapping under them is returned as is).
ALLOWED_TAGS = frozenset({"!!opencv-matrix", "!!opencv-nd-matrix"})
MAX_DEPTH = 64

_INT = re.compile(r"[-+]?[0-9]+\Z")
#: A decimal number as calibration files and people write it: no digit separators (``1_0``), no
#: hexadecimal, no words.
DECIMAL = re.compile(r"[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?\Z")
_SPECIAL_FLOATS = {
    ".inf": float("inf"),
    "+.inf": float("inf"),
    "-.inf": float("-inf"),
    ".nan": float("nan"),
}
_BRACKETS = re.compile(r"[\[\]{}]")
_NULLS = frozenset({"", "~", "null", "Null", "NULL"})
_TRUE = frozenset({"true", "True", "TRUE"})
_FALSE = frozenset({"false", "False", "FALSE"})


class YamlError(ValueError):
    """Malformed or unsupported YAML; the message names the line."""


def resolve_plain(text: str) -> Any:
    """The value of a plain (unquoted) scalar."""
    if text in _NULLS:
        return None
    if text in _TRUE:
        return True
    if text in _FALSE:
        return False
    if _INT.match(text):
        return int(text)
    if DECIMAL.match(text):
        return float(text)
    special = _SPECIAL_FLOATS.get(text.lower())
    if special is not None:
        return special
    return text


def parse_decimal(text: str) -> float:
    """A finite float from strictly numeric text; ValueError saying what is wrong otherwise
    (a quoted number, digit separators, NaN or infinity, or not a number)."""
    s = text.strip()
    if not DECIMAL.match(s):
        if s[:1] in "\"'" and s[-1:] == s[:1] and DECIMAL.match(s[1:-1].strip()):
            raise ValueError(f"{text!r} is a quoted number; write it without quotes")
        if "_" in s and DECIMAL.match(s.replace("_", "")):
            raise ValueError(f"{text!r}: digit separators (_) are not accepted")
        if s.lower().lstrip("+-.") in ("nan", "inf", "infinity"):
            raise ValueError(f"{text!r} is not a finite number")
        raise ValueError(f"{text!r} is not a number")
    value = float(s)
    if not math.isfinite(value):
        raise ValueError(f"{text!r} is too large for a float (not a finite number)")
    return value


class _Line:
    __slots__ = ("indent", "number", "text")

    def __init__(self, number: int, indent: int, text: str):
        self.number = number
        self.indent = indent
        self.text = text


def _strip_comment(text: str, number: int) -> str:
    """The line without its comment (a ``#`` at the start or after whitespace, outside quotes)."""
    if "#" not in text:
        return text.rstrip()
    quote = None
    i = 0
    n = len(text)
    while i < n:
        c = text[i]
        if quote:
            if c == quote:
                if quote == "'" and i + 1 < n and text[i + 1] == "'":
                    i += 2
                    continue
                quote = None
            elif c == "\\" and quote == '"':
                i += 1
        elif c in "'\"" and (i == 0 or text[i - 1] in " \t[{,:-"):
            quote = c
        elif c == "#" and (i == 0 or text[i - 1] in " \t"):
            return text[:i].rstrip()
        i += 1
    return text.rstrip()


def _logical_lines(text: str) -> List[_Line]:
    lines: List[_Line] = []
    started = False
    for number, raw in enumerate(text.splitlines(), 1):
        body = raw.lstrip(" ")
        indent = len(raw) - len(body)
        if body.startswith("\t") or (not body.strip() and "\t" in raw):
            if body.strip():
                raise YamlError(f"line {number}: tab in indentation (YAML indents with spaces)")
            continue
        body = _strip_comment(body, number)
        if not body:
            continue
        if not started and indent == 0 and body.startswith("%"):
            continue  # directive (%YAML 1.2, OpenCV's %YAML:1.0)
        if indent == 0 and (body == "---" or body.startswith("--- ")):
            if started:
                raise YamlError(f"line {number}: a second YAML document (only one is read)")
            started = True
            rest = body[3:].strip()
            if rest:
                lines.append(_Line(number, 0, rest))
            continue
        if indent == 0 and body == "...":
            break
        started = True
        lines.append(_Line(number, indent, body))
    return lines


def _check_node_prefix(text: str, number: int) -> Tuple[Optional[str], str]:
    """Splits an optional tag off a value; refuses anchors, aliases and block scalars."""
    tag = None
    if text.startswith("&"):
        raise YamlError(f"line {number}: YAML anchors (&name) are not accepted in this file")
    if text.startswith("*"):
        raise YamlError(f"line {number}: YAML aliases (*name) are not accepted in this file")
    if text.startswith("!"):
        tag, _, text = text.partition(" ")
        if tag not in ALLOWED_TAGS:
            raise YamlError(f"line {number}: YAML tag {tag} is not accepted (only {', '.join(sorted(ALLOWED_TAGS))})")
        text = text.strip()
        if text.startswith(("&", "*", "!")):
            return _check_node_prefix(text, number)
    if text[:1] in ("|", ">"):
        raise YamlError(f"line {number}: YAML block scalars (| or >) are not supported in this file")
    return tag, text


class _FlowParser:
    """Flow collections and scalars of one (possibly joined multi-line) value."""

    def __init__(self, text: str, number: int):
        self.s = text
        self.i = 0
        self.number = number

    def error(self, message: str) -> YamlError:
        return YamlError(f"line {self.number}: {message}")

    def skip_space(self) -> None:
        s, i = self.s, self.i
        while i < len(s) and s[i] in " \t\n":
            i += 1
        self.i = i

    def parse_value(self, depth: int) -> Any:
        if depth > MAX_DEPTH:
            raise self.error(f"collections nested more than {MAX_DEPTH} deep")
        self.skip_space()
        if self.i >= len(self.s):
            return None
        c = self.s[self.i]
        if c == "!":
            raise self.error("YAML tags inside [...] or {...} are not accepted")
        if c in "&*":
            _check_node_prefix(self.s[self.i :], self.number)
        if c == "[":
            return self.parse_sequence(depth)
        if c == "{":
            return self.parse_mapping(depth)
        if c in "'\"":
            return self.parse_quoted()
        return resolve_plain(self.parse_plain())

    def parse_sequence(self, depth: int) -> List[Any]:
        self.i += 1
        out: List[Any] = []
        while True:
            self.skip_space()
            if self.i >= len(self.s):
                raise self.error("unclosed [")
            if self.s[self.i] == "]":
                self.i += 1
                return out
            out.append(self.parse_value(depth + 1))
            self.skip_space()
            if self.i < len(self.s) and self.s[self.i] == ",":
                self.i += 1
            elif self.i < len(self.s) and self.s[self.i] == "]":
                continue
            else:
                raise self.error("expected , or ] in a [...] list")

    def parse_mapping(self, depth: int) -> Dict[str, Any]:
        self.i += 1
        out: Dict[str, Any] = {}
        while True:
            self.skip_space()
            if self.i >= len(self.s):
                raise self.error("unclosed {")
            if self.s[self.i] == "}":
                self.i += 1
                return out
            if self.s[self.i] in "'\"":
                key = self.parse_quoted()
            else:
                key = self.parse_plain()
            self.skip_space()
            if self.i >= len(self.s) or self.s[self.i] != ":":
                raise self.error(f"expected ':' after key {key!r} in a {{...}} mapping")
            self.i += 1
            if key in out:
                raise self.error(f"duplicate key {key!r}")
            out[key] = self.parse_value(depth + 1)
            self.skip_space()
            if self.i < len(self.s) and self.s[self.i] == ",":
                self.i += 1
            elif self.i < len(self.s) and self.s[self.i] == "}":
                continue
            else:
                raise self.error("expected , or } in a {...} mapping")

    def parse_plain(self) -> str:
        s, i = self.s, self.i
        start = i
        while i < len(s):
            c = s[i]
            if c in ",[]{}":
                break
            if c == ":" and (i + 1 == len(s) or s[i + 1] in " \t\n,[]{}"):
                break
            i += 1
        self.i = i
        return " ".join(s[start:i].split())

    def parse_quoted(self) -> str:
        s = self.s
        quote = s[self.i]
        i = self.i + 1
        parts = []
        while True:
            j = s.find(quote, i) if quote == "'" else _find_unescaped(s, i)
            if j < 0:
                raise self.error(f"unclosed {quote}")
            if "\n" in s[i:j]:
                raise self.error("quoted strings spanning lines are not supported")
            if quote == "'":
                parts.append(s[i:j])
                if j + 1 < len(s) and s[j + 1] == "'":
                    parts.append("'")
                    i = j + 2
                    continue
                self.i = j + 1
                return "".join(parts)
            self.i = j + 1
            return _unescape(s[i:j], self.number)


def _find_unescaped(s: str, i: int) -> int:
    while True:
        j = s.find('"', i)
        if j < 0:
            return -1
        backslashes = 0
        k = j - 1
        while k >= i and s[k] == "\\":
            backslashes += 1
            k -= 1
        if backslashes % 2 == 0:
            return j
        i = j + 1


_ESCAPES = {"n": "\n", "t": "\t", "r": "\r", "0": "\0", '"': '"', "\\": "\\", "/": "/", " ": " "}


def _unescape(body: str, number: int) -> str:
    if "\\" not in body:
        return body
    out = []
    i = 0
    while i < len(body):
        c = body[i]
        if c != "\\":
            out.append(c)
            i += 1
            continue
        nxt = body[i + 1 : i + 2]
        if nxt in _ESCAPES:
            out.append(_ESCAPES[nxt])
            i += 2
        elif nxt in ("x", "u", "U"):
            width = {"x": 2, "u": 4, "U": 8}[nxt]
            digits = body[i + 2 : i + 2 + width]
            try:
                out.append(chr(int(digits, 16)))
            except ValueError:
                raise YamlError(f"line {number}: bad escape \\{nxt}{digits}") from None
            i += 2 + width
        else:
            raise YamlError(f"line {number}: unknown escape \\{nxt}")
    return "".join(out)


def _flow_end(lines: List[_Line], start: int, offset: int) -> int:
    """Index of the line where the flow collection starting at ``lines[start].text[offset]``
    closes (one linear scan, tracking brackets and quotes)."""
    depth = 0
    quote = None
    for k in range(start, len(lines)):
        s = lines[k].text
        i = offset if k == start else 0
        if quote is None and "'" not in s and '"' not in s:
            # Fast path: only brackets matter on a line without quotes.
            for m in _BRACKETS.finditer(s, i):
                depth += 1 if m.group() in "[{" else -1
                if depth == 0:
                    return k
            continue
        while i < len(s):
            c = s[i]
            if quote:
                if c == quote:
                    quote = None
                elif c == "\\" and quote == '"':
                    i += 1
            elif c in "'\"" and (i == 0 or s[i - 1] in " \t[{,:"):
                quote = c
            elif c in "[{":
                depth += 1
            elif c in "]}":
                depth -= 1
                if depth == 0:
                    return k
            i += 1
        if quote:
            raise YamlError(f"line {lines[k].number}: quoted strings spanning lines are not supported")
    raise YamlError(f"line {lines[start].number}: unclosed {lines[start].text[offset]}")


def _split_key(text: str, number: int) -> Optional[Tuple[str, str]]:
    """(key, rest) of a ``key: value`` line, or None when the line is not a mapping entry."""
    if text[:1] in "'\"":
        p = _FlowParser(text, number)
        key = p.parse_quoted()
        rest = text[p.i :]
        if rest == ":" or rest.startswith((": ", ":\t")):
            return key, rest[1:].strip()
        return None
    if text[:1] in "[{?":
        if text[:1] == "?":
            raise YamlError(f"line {number}: complex mapping keys (?) are not supported")
        return None
    i = 0
    while True:
        j = text.find(":", i)
        if j < 0:
            return None
        if j + 1 == len(text) or text[j + 1] in " \t":
            return " ".join(text[:j].split()), text[j + 1 :].strip()
        i = j + 1


class _BlockParser:
    def __init__(self, lines: List[_Line]):
        self.lines = lines
        self.k = 0

    def parse_node(self, indent: int, depth: int) -> Any:
        if depth > MAX_DEPTH:
            raise YamlError(f"line {self.lines[self.k].number}: blocks nested more than {MAX_DEPTH} deep")
        line = self.lines[self.k]
        if line.text == "-" or line.text.startswith("- "):
            return self.parse_sequence(line.indent, depth)
        if _split_key(line.text, line.number) is not None:
            return self.parse_mapping(line.indent, depth)
        # A lone scalar or flow collection as the whole node.
        return self.inline_value(line.text, depth)

    def inline_value(self, text: str, depth: int) -> Any:
        """The value ``text`` (a suffix of the current line; a flow collection may take more
        lines); advances past it."""
        line = self.lines[self.k]
        _, text = _check_node_prefix(text, line.number)
        if text[:1] in "[{":
            start_offset = len(line.text) - len(text)
            end = _flow_end(self.lines, self.k, start_offset)
            joined = "\n".join([line.text[start_offset:]] + [ln.text for ln in self.lines[self.k + 1 : end + 1]])
            p = _FlowParser(joined, line.number)
            value = p.parse_value(depth)
            if joined[p.i :].strip():
                raise YamlError(f"line {self.lines[end].number}: unexpected text after a flow collection")
            self.k = end + 1
            self.reject_continuation(self.lines[end])
            return value
        p = _FlowParser(text, line.number)
        if text[:1] in "'\"":
            value = p.parse_quoted()
            if text[p.i :].strip():
                raise YamlError(f"line {line.number}: unexpected text after a quoted string")
        else:
            if any(c in text for c in "[]{}"):
                value = text  # a plain scalar may hold brackets mid-text in block context
            else:
                value = resolve_plain(" ".join(text.split()))
        self.k += 1
        self.reject_continuation(line)
        return value

    def reject_continuation(self, line: _Line) -> None:
        if self.k < len(self.lines) and self.lines[self.k].indent > line.indent:
            nxt = self.lines[self.k]
            if _split_key(nxt.text, nxt.number) is None and not nxt.text.startswith("- "):
                raise YamlError(f"line {nxt.number}: multi-line plain scalars are not supported")
            raise YamlError(f"line {nxt.number}: unexpected indentation")

    def parse_mapping(self, indent: int, depth: int) -> Dict[str, Any]:
        out: Dict[str, Any] = {}
        while self.k < len(self.lines):
            line = self.lines[self.k]
            if line.indent < indent:
                break
            if line.indent > indent:
                raise YamlError(f"line {line.number}: unexpected indentation")
            split = _split_key(line.text, line.number)
            if split is None:
                if line.text == "-" or line.text.startswith("- "):
                    raise YamlError(f"line {line.number}: a list item where a 'key: value' was expected")
                raise YamlError(f"line {line.number}: expected 'key: value'")
            key, rest = split
            if key in out:
                raise YamlError(f"line {line.number}: duplicate key {key!r}")
            tag, rest_after_tag = _check_node_prefix(rest, line.number) if rest else (None, "")
            if rest_after_tag:
                out[key] = self.inline_value(rest, depth + 1)
                continue
            self.k += 1
            if self.k < len(self.lines):
                nxt = self.lines[self.k]
                if nxt.indent > indent or (
                    nxt.indent == indent and (nxt.text == "-" or nxt.text.startswith("- ")) and tag is None
                ):
                    out[key] = self.parse_node(nxt.indent, depth + 1)
                    continue
            out[key] = {} if tag else None
        return out

    def parse_sequence(self, indent: int, depth: int) -> List[Any]:
        out: List[Any] = []
        while self.k < len(self.lines):
            line = self.lines[self.k]
            if line.indent != indent or not (line.text == "-" or line.text.startswith("- ")):
                if line.indent > indent:
                    raise YamlError(f"line {line.number}: unexpected indentation")
                break
            rest = line.text[1:].lstrip(" ")
            if not rest:
                self.k += 1
                if self.k < len(self.lines) and self.lines[self.k].indent > indent:
                    out.append(self.parse_node(self.lines[self.k].indent, depth + 1))
                else:
                    out.append(None)
                continue
            inner_indent = indent + (len(line.text) - len(rest))
            if rest == "-" or rest.startswith("- ") or _split_key(rest, line.number) is not None:
                # "- key: value" (or a nested "- - x"): the rest of the line starts a block node
                # indented at its own column.
                self.lines[self.k] = _Line(line.number, inner_indent, rest)
                out.append(self.parse_node(inner_indent, depth + 1))
                continue
            out.append(self.inline_value(rest, depth + 1))
        return out


def load_yaml(text: str) -> Any:
    """The one document of ``text`` as dicts, lists, str, int, float, bool and None."""
    lines = _logical_lines(text)
    if not lines:
        return None
    parser = _BlockParser(lines)
    root_indent = lines[0].indent
    value = parser.parse_node(root_indent, 0)
    if parser.k < len(lines):
        line = lines[parser.k]
        raise YamlError(f"line {line.number}: unexpected text (wrong indentation?)")
    return value
