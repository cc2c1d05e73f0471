"""``machinedsl lsp``: the Language Server Protocol over stdio, on pygls (docs/editor.md).

The protocol only: each request is answered by the pure functions of ``machinedsl.lsp`` (analysis, hover,
completion, outline, the name index) and ``machinedsl.language.format``, and their 1-based character positions are
turned into the protocol's 0-based lines and UTF-16 columns here, at the edge. The server keeps one Analysis per
open document (dropped when the editor closes it) and the last syntax tree that parsed, for completion while a line
is half-written: its memory is that of the open documents.
"""

from __future__ import annotations

import gc
import json
import re
from pathlib import Path
from urllib.parse import unquote, urlparse

from lsprotocol import types as lsp
from pygls.lsp.server import LanguageServer

from machinedsl.errors import Diagnostic, MachineFileError
from machinedsl.language import ast
from machinedsl.language.format import FormatError, format_machine
from machinedsl.language.parse import parser
from machinedsl.lsp import complete, outline
from machinedsl.lsp.analysis import Analysis, analyse, normalised
from machinedsl.lsp.hover import hover
from machinedsl.lsp.index import Occurrence, Span, at, definition, same
from machinedsl.lsp.memo import Bounded, remembering
from machinedsl.lsp.positions import Positions
from machinedsl.terms import available_models
from machinedsl.version import __version__

SOURCE = "machinedsl"
NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
#: names the language reserves (a body, axis or param cannot be renamed to them, nor to a keyword)
RESERVED = {"t", "pi", "sqrt", "abs", "q", "dir", "sin", "cos", "tan"}

_COMPLETION_KINDS = {
    complete.KEYWORD: lsp.CompletionItemKind.Keyword, complete.BODY: lsp.CompletionItemKind.Class,
    complete.AXIS: lsp.CompletionItemKind.Field, complete.TERM: lsp.CompletionItemKind.Property,
    complete.MODEL: lsp.CompletionItemKind.Function, complete.ARGUMENT: lsp.CompletionItemKind.Variable,
    complete.UNIT: lsp.CompletionItemKind.Unit, complete.PARAM: lsp.CompletionItemKind.Constant,
    complete.SENSOR: lsp.CompletionItemKind.Variable,
    complete.VALUE: lsp.CompletionItemKind.Value,
}
_SYMBOL_KINDS = {
    outline.MACHINE: lsp.SymbolKind.Module, outline.PARAM: lsp.SymbolKind.Constant,
    outline.SENSOR: lsp.SymbolKind.Variable,
    outline.BODY: lsp.SymbolKind.Object, outline.AXIS_BODY: lsp.SymbolKind.Class,
    outline.ERRORS: lsp.SymbolKind.Namespace, outline.TERM: lsp.SymbolKind.Property,
}


# ---- diagnostics ------------------------------------------------------------------------------------------------
def diagnostic_range(where: Positions, d: Diagnostic) -> lsp.Range:
    """Where ``check`` puts its caret: from the column to the end column (one character when there is none)."""
    loc = d.location
    if loc is None:
        return lsp.Range(lsp.Position(0, 0), lsp.Position(0, 0))
    end = loc.end_column if loc.end_column is not None else loc.column + 1
    return where.range(Span(loc.line, loc.column, end))


def to_protocol(analysis: Analysis, where: Positions, d: Diagnostic, uri: str,
                severity: lsp.DiagnosticSeverity) -> lsp.Diagnostic:
    """One problem as ``check`` words it (what is wrong — what would be right); a "did you mean" also as related
    information pointing at the suggested name's definition and as data for the quick fix."""
    message = f"{d.message} — {d.hint}" if d.hint else d.message
    related = None
    if d.replacement is not None:
        target = next((o for o in analysis.names if o.definition and o.name in (d.replacement,
                       d.replacement.removeprefix("of="))), None)
        if target is not None:
            related = [lsp.DiagnosticRelatedInformation(
                lsp.Location(uri, where.range(target.span)),
                f"did you mean '{target.name}'? ({target.kind} defined here)")]
    return lsp.Diagnostic(diagnostic_range(where, d), message, severity, source=SOURCE,
                          related_information=related,
                          data={"replacement": d.replacement} if d.replacement is not None else None)


def diagnostics(analysis: Analysis, uri: str, encoding: str = "utf-16") -> list[lsp.Diagnostic]:
    where = Positions(analysis.lines, encoding)
    return ([to_protocol(analysis, where, d, uri, lsp.DiagnosticSeverity.Error) for d in analysis.errors]
            + [to_protocol(analysis, where, d, uri, lsp.DiagnosticSeverity.Warning) for d in analysis.warnings])


def path_of(uri: str) -> str:
    """The file path of a ``file:`` URI (the name ``check`` would print); other URIs as they are."""
    parsed = urlparse(uri)
    return unquote(parsed.path) if parsed.scheme == "file" else uri


# ---- the server ---------------------------------------------------------------------------------------------------
class MachineServer(LanguageServer):
    """The language server: the analyses of the open documents and the last syntax tree of each that parsed."""

    def __init__(self) -> None:
        super().__init__("machinedsl", __version__)
        self.analyses: dict[str, Analysis] = {}
        self.last_syntax: dict[str, ast.MachineNode] = {}
        self.models = remembering(available_models())
        self.literals = Bounded()

    def refresh(self, uri: str) -> Analysis:
        """Analyse the document's current text, keep it, and publish its diagnostics. The cycle collector waits
        until they are sent (a 2,000-line file makes some 40,000 objects, and a collection in the middle of the
        check doubled its time); reference counting frees the old version's tree at once, as ever."""
        document = self.workspace.get_text_document(uri)
        gc.disable()
        try:
            analysis = analyse(document.source, path_of(uri), self.analyses.get(uri), self.models, self.literals)
            self.analyses[uri] = analysis
            if analysis.syntax is not None:
                self.last_syntax[uri] = analysis.syntax
            self.text_document_publish_diagnostics(
                lsp.PublishDiagnosticsParams(uri, diagnostics(analysis, uri, self.encoding), version=document.version))
        finally:
            gc.enable()
        return analysis

    def analysis(self, uri: str) -> Analysis:
        return self.analyses.get(uri) or self.refresh(uri)

    @property
    def encoding(self) -> str:
        """The position encoding agreed with the client at start-up (``utf-16`` unless it preferred another)."""
        return str(self.workspace.position_encoding or "utf-16")

    def positions(self, analysis: Analysis) -> Positions:
        return Positions(analysis.lines, self.encoding)

    def forget(self, uri: str) -> None:
        self.analyses.pop(uri, None)
        self.last_syntax.pop(uri, None)
        self.text_document_publish_diagnostics(lsp.PublishDiagnosticsParams(uri, []))


def _occurrence(server: MachineServer, uri: str, pos: lsp.Position) -> tuple[Analysis, Positions, Occurrence | None]:
    analysis = server.analysis(uri)
    where = server.positions(analysis)
    return analysis, where, at(analysis.names, *where.cursor(pos))


def _symbol(where: Positions, s: outline.Symbol) -> lsp.DocumentSymbol:
    whole = lsp.Range(where.position(*s.first), where.position(*s.last))
    return lsp.DocumentSymbol(s.name, _SYMBOL_KINDS[s.kind], whole, where.range(s.span), detail=s.detail or None,
                              children=[_symbol(where, c) for c in s.children])


def _completion(item: complete.Item) -> lsp.CompletionItem:
    return lsp.CompletionItem(item.label, kind=_COMPLETION_KINDS[item.kind], detail=item.detail or None,
                              insert_text=item.insert,
                              insert_text_format=lsp.InsertTextFormat.Snippet if item.snippet else None)


def _rename_edits(analysis: Analysis, where: Positions, target: Occurrence, new: str, uri: str) -> lsp.WorkspaceEdit:
    edits = [lsp.TextEdit(where.range(o.span), new) for o in same(analysis.names, target)]
    return lsp.WorkspaceEdit(changes={uri: edits})


#: at most this many of a diagnose result's missing effects are offered (each is checked before it is offered)
MISSING_OFFERED = 5


def diagnose_result(path: str) -> Path:
    """Where ``machinedsl diagnose FILE.machine ... --json`` is looked for: FILE.diagnose.json beside the file."""
    return Path(path).with_suffix(".diagnose.json")


def missing_effect_actions(ls: MachineServer, uri: str) -> list[lsp.CodeAction]:
    """"Add the missing effect" for each effect a diagnose result beside the file names (its ``missing`` entries'
    snippets, inserted before the machine's closing brace as docs/identify.md says to paste them), each offered only
    when the machine with it checks clean."""
    result = diagnose_result(path_of(uri))
    analysis = ls.analysis(uri)
    if analysis.syntax is None or analysis.syntax.pos.end_line is None or not result.is_file():
        return []
    try:
        missing = json.loads(result.read_text(encoding="utf-8")).get("missing") or []
    except (OSError, ValueError, AttributeError):
        return []
    closing = analysis.syntax.pos.end_line
    if not analysis.lines[closing - 1].lstrip().startswith("}"):
        return []  # the closing brace shares its line with a statement: no line to insert before
    text = "\n".join(analysis.lines)
    where = ls.positions(analysis)
    actions = []
    for entry in missing[:MISSING_OFFERED]:
        snippet = entry.get("snippet") if isinstance(entry, dict) else None
        if not isinstance(snippet, str) or "\n" in snippet:
            continue
        lines = list(analysis.lines)
        lines.insert(closing - 1, "    " + snippet)
        if analyse("\n".join(lines), path_of(uri), None, ls.models, ls.literals).errors or text == "\n".join(lines):
            continue
        edit = lsp.TextEdit(lsp.Range(where.position(closing, 1), where.position(closing, 1)), "    " + snippet + "\n")
        cause = f" — {entry['cause']}" if isinstance(entry.get("cause"), str) and entry["cause"] else ""
        actions.append(lsp.CodeAction(f"Add the missing effect: {snippet} ({result.name}{cause})",
                                      kind=lsp.CodeActionKind.QuickFix, edit=lsp.WorkspaceEdit(changes={uri: [edit]})))
    return actions


def build_server() -> MachineServer:
    """The server with every feature registered (started by ``machinedsl lsp`` with ``start_io``)."""
    server = MachineServer()

    @server.feature(lsp.TEXT_DOCUMENT_DID_OPEN)
    def did_open(ls: MachineServer, params: lsp.DidOpenTextDocumentParams) -> None:
        ls.refresh(params.text_document.uri)

    @server.feature(lsp.TEXT_DOCUMENT_DID_CHANGE)
    def did_change(ls: MachineServer, params: lsp.DidChangeTextDocumentParams) -> None:
        ls.refresh(params.text_document.uri)

    @server.feature(lsp.TEXT_DOCUMENT_DID_CLOSE)
    def did_close(ls: MachineServer, params: lsp.DidCloseTextDocumentParams) -> None:
        ls.forget(params.text_document.uri)

    @server.feature(lsp.TEXT_DOCUMENT_HOVER)
    def on_hover(ls: MachineServer, params: lsp.HoverParams) -> lsp.Hover | None:
        analysis = ls.analysis(params.text_document.uri)
        where = ls.positions(analysis)
        found = hover(analysis, *where.cursor(params.position))
        if found is None:
            return None
        return lsp.Hover(lsp.MarkupContent(lsp.MarkupKind.Markdown, found.text), where.range(found.span))

    @server.feature(lsp.TEXT_DOCUMENT_COMPLETION, lsp.CompletionOptions(trigger_characters=[" ", "(", ",", "="]))
    def on_completion(ls: MachineServer, params: lsp.CompletionParams) -> lsp.CompletionList:
        uri = params.text_document.uri
        text = normalised(ls.workspace.get_text_document(uri).source)
        line, column = Positions(tuple(text.split("\n")), ls.encoding).cursor(params.position)
        ls.analysis(uri)
        items = complete.completions(text, line, column, ls.last_syntax.get(uri))
        return lsp.CompletionList(False, [_completion(i) for i in items])

    @server.feature(lsp.TEXT_DOCUMENT_DEFINITION)
    def on_definition(ls: MachineServer, params: lsp.DefinitionParams) -> lsp.Location | None:
        analysis, where, found = _occurrence(ls, params.text_document.uri, params.position)
        target = definition(analysis.names, found) if found is not None else None
        if target is None:
            return None
        return lsp.Location(params.text_document.uri, where.range(target.span))

    @server.feature(lsp.TEXT_DOCUMENT_REFERENCES)
    def on_references(ls: MachineServer, params: lsp.ReferenceParams) -> list[lsp.Location]:
        analysis, where, found = _occurrence(ls, params.text_document.uri, params.position)
        if found is None:
            return []
        hits = same(analysis.names, found)
        if not params.context.include_declaration:
            hits = [o for o in hits if not o.definition]
        return [lsp.Location(params.text_document.uri, where.range(o.span)) for o in hits]

    @server.feature(lsp.TEXT_DOCUMENT_PREPARE_RENAME)
    def on_prepare_rename(ls: MachineServer, params: lsp.PrepareRenameParams) -> lsp.Range | None:
        analysis, where, found = _occurrence(ls, params.text_document.uri, params.position)
        return where.range(found.span) if found is not None else None

    @server.feature(lsp.TEXT_DOCUMENT_RENAME, lsp.RenameOptions(prepare_provider=True))
    def on_rename(ls: MachineServer, params: lsp.RenameParams) -> lsp.WorkspaceEdit | None:
        analysis, where, found = _occurrence(ls, params.text_document.uri, params.position)
        if found is None:
            return None
        new = params.new_name
        if not NAME.fullmatch(new) or new in RESERVED or new in complete.keywords().values():
            raise ValueError(f"'{new}' cannot name a {found.kind}: a name is a letter or _ then letters, digits or _, "
                             "and no keyword or reserved name")
        taken = {o.name for o in analysis.names if o.kind == found.kind and o.definition}
        if new in taken and new != found.name:
            raise ValueError(f"a {found.kind} named '{new}' exists already; choose another name")
        return _rename_edits(analysis, where, found, new, params.text_document.uri)

    @server.feature(lsp.TEXT_DOCUMENT_DOCUMENT_SYMBOL)
    def on_symbols(ls: MachineServer, params: lsp.DocumentSymbolParams) -> list[lsp.DocumentSymbol]:
        analysis = ls.analysis(params.text_document.uri)
        if analysis.syntax is None:
            return []
        where = ls.positions(analysis)
        return [_symbol(where, s) for s in outline.outline(analysis.syntax, analysis.lines)]

    @server.feature(lsp.TEXT_DOCUMENT_FORMATTING)
    def on_format(ls: MachineServer, params: lsp.DocumentFormattingParams) -> list[lsp.TextEdit] | None:
        document = ls.workspace.get_text_document(params.text_document.uri)
        try:
            formatted = format_machine(normalised(document.source), path_of(params.text_document.uri))
        except (MachineFileError, FormatError):  # a syntax error (shown as a diagnostic), or the formatter's refusal
            return None
        if formatted == document.source:
            return []
        lines = tuple(document.source.split("\n"))
        end = Positions(lines, ls.encoding).position(len(lines), len(lines[-1]) + 1)
        return [lsp.TextEdit(lsp.Range(lsp.Position(0, 0), end), formatted)]

    @server.feature(lsp.TEXT_DOCUMENT_CODE_ACTION,
                    lsp.CodeActionOptions(code_action_kinds=[lsp.CodeActionKind.QuickFix]))
    def on_code_action(ls: MachineServer, params: lsp.CodeActionParams) -> list[lsp.CodeAction]:
        actions = []
        for d in params.context.diagnostics:
            replacement = (d.data or {}).get("replacement") if isinstance(d.data, dict) else None
            if d.source != SOURCE or not replacement:
                continue
            edit = lsp.WorkspaceEdit(changes={params.text_document.uri: [lsp.TextEdit(d.range, replacement)]})
            actions.append(lsp.CodeAction(f"Change to '{replacement}'", kind=lsp.CodeActionKind.QuickFix,
                                          diagnostics=[d], edit=edit, is_preferred=True))
        return actions + missing_effect_actions(ls, params.text_document.uri)

    return server


def run_stdio() -> None:
    """Serve one editor over stdin/stdout until it says exit. What is loaded once (the grammar's parser, the term
    models, sympy) is moved out of the cycle collector's sight before serving: it lives as long as the server, and
    each collection would otherwise walk it again."""
    server = build_server()
    parser()
    gc.collect()
    gc.freeze()
    server.start_io()
