"""MISRA C:2012 rules that cppcheck 2.10's addon does not find in the generated C, checked by a
reading of our own: the essentially Boolean type (rules 10.1, 10.3 where a Boolean meets a
number, 14.4), side effects in the right operand of `&&` and `||` (13.5), an unconditional
`break` ending every switch clause (16.3), and, per configuration, no macro naming an identifier
the unit declares (5.5, where cppcheck counts the macros of inactive `#ifdef` blocks too).

Each source is preprocessed by gcc against small stand-ins of the three headers it may include
(declarations only, so the parser meets no compiler extension) and parsed by pycparser; the
essential type of every expression is worked out from its declarations as MISRA defines it:
a comparison, `!`, `&&`, `||`, `true`, `false` and a `bool` are Boolean; an `unsigned` or a `U`
constant is unsigned; the other integers are signed; `float`/`double` are floating.

What it does not do: the rest of the essential type model (10.4-10.8: narrower/wider, mixed
signedness), which cppcheck checks. A finding names the file and line of the original source.
"""

from __future__ import annotations

import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

from pycparser import c_ast, c_parser

from .misra import Finding

# Stand-ins for the headers the generated sources include: the declarations they use, no more.
_FAKE = {
    "math.h": "".join(f"double {f}(double);\nfloat {f}f(float);\n"
                      for f in ("sin", "cos", "sqrt", "fabs", "exp"))
    + "double pow(double, double);\nfloat powf(float, float);\n"
    + "double copysign(double, double);\nfloat copysignf(float, float);\n",
    "stdbool.h": "typedef _Bool bool;\nenum { false = 0, true = 1 };\n",
    "stddef.h": "#define NULL ((void *)0)\ntypedef unsigned long size_t;\n",
}
_RELATIONAL = {"==", "!=", "<", ">", "<=", ">=", "&&", "||"}
_BITWISE = {"&", "|", "^", "<<", ">>"}
_ARITHMETIC = {"+", "-", "*", "/", "%", "<", ">", "<=", ">="}
_SIDE_EFFECT_UNARY = {"++", "--", "p++", "p--"}


@dataclass(frozen=True)
class Type:
    kind: str  # bool | signed | unsigned | float | pointer | array | struct | void | function
    of: Type | str | None = None  # pointee/element/return type, or the struct's name
    const: bool = False  # of the pointee, for a pointer


_BOOL, _SIGNED, _UNSIGNED, _FLOAT = Type("bool"), Type("signed"), Type("unsigned"), Type("float")


class _Unit:
    """One parsed translation unit: its typedefs, structs, functions and their purity."""

    def __init__(self, ast: c_ast.FileAST) -> None:
        self.typedefs: dict[str, c_ast.Node] = {}
        self.structs: dict[str, dict[str, c_ast.Node]] = {}
        self.globals: dict[str, Type] = {}
        self.bodies: dict[str, c_ast.FuncDef] = {}
        for ext in ast.ext:
            if isinstance(ext, c_ast.Typedef):
                self.typedefs[ext.name] = ext.type
                self._struct(ext.type, ext.name)
            elif isinstance(ext, c_ast.Decl):
                self._struct(ext.type, None)
                if ext.name:
                    self.globals[ext.name] = self.type_of(ext.type)
            elif isinstance(ext, c_ast.FuncDef):
                self.globals[ext.decl.name] = self.type_of(ext.decl.type)
                self.bodies[ext.decl.name] = ext
        self._pure: dict[str, bool] = {}

    def _struct(self, node: c_ast.Node, alias: str | None) -> None:
        inner = node.type if isinstance(node, c_ast.TypeDecl) else node
        if isinstance(inner, c_ast.Struct) and inner.decls is not None:
            members = {d.name: d.type for d in inner.decls}
            for name in (inner.name, alias):
                if name:
                    self.structs[name] = members

    def type_of(self, node: c_ast.Node) -> Type:
        if isinstance(node, c_ast.TypeDecl):
            return self.type_of(node.type)
        if isinstance(node, c_ast.PtrDecl):
            pointee = node.type
            const = isinstance(pointee, c_ast.TypeDecl) and "const" in pointee.quals
            return Type("pointer", self.type_of(pointee), const)
        if isinstance(node, c_ast.ArrayDecl):
            return Type("array", self.type_of(node.type),
                        isinstance(node.type, c_ast.TypeDecl) and "const" in node.type.quals)
        if isinstance(node, c_ast.FuncDecl):
            return Type("function", self.type_of(node.type))
        if isinstance(node, c_ast.Struct):
            return Type("struct", node.name)
        if isinstance(node, c_ast.Enum):
            return _SIGNED
        if isinstance(node, c_ast.IdentifierType):
            names = node.names
            if names == ["_Bool"]:
                return _BOOL
            if names[0] in self.typedefs:
                alias = self.typedefs[names[0]]
                inner = alias.type if isinstance(alias, c_ast.TypeDecl) else alias
                if isinstance(inner, c_ast.Struct) and inner.name is None:
                    return Type("struct", names[0])
                return self.type_of(alias)
            if "float" in names or "double" in names:
                return _FLOAT
            if "void" in names:
                return Type("void")
            return _UNSIGNED if "unsigned" in names else _SIGNED
        return Type("void")

    def pure(self, name: str) -> bool:
        """No persistent side effect: a function of this unit that takes no pointer to writable
        data and calls only pure functions (a library call may write errno: not pure)."""
        if name not in self.bodies:
            return False
        if name not in self._pure:
            self._pure[name] = False  # recursion: assume the worst
            fn = self.bodies[name]
            params = fn.decl.type.args.params if fn.decl.type.args else []
            writable = any(isinstance(p, c_ast.Decl)
                           and self.type_of(p.type).kind in ("pointer", "array")
                           and not self.type_of(p.type).const for p in params)
            calls = [n for n in _walk(fn.body) if isinstance(n, c_ast.FuncCall)]
            self._pure[name] = not writable and all(
                isinstance(c.name, c_ast.ID) and self.pure(c.name.name) for c in calls)
        return self._pure[name]


def _walk(node: c_ast.Node):
    yield node
    for _, child in node.children():
        yield from _walk(child)


class _Checker(c_ast.NodeVisitor):
    def __init__(self, unit: _Unit) -> None:
        self.unit = unit
        self.scope: dict[str, Type] = {}
        self.returns = Type("void")  # the type the function being read returns
        self.found: list[Finding] = []

    def report(self, node: c_ast.Node, rule: str) -> None:
        coord = node.coord
        self.found.append(Finding(Path(coord.file).name if coord else "?",
                                  coord.line if coord else 0, rule))

    # -- the essential type of an expression
    def etype(self, node: c_ast.Node | None) -> Type:
        if node is None:
            return Type("void")
        if isinstance(node, c_ast.Constant):
            if node.type in ("double", "float"):
                return _FLOAT
            if node.type == "string":
                return Type("pointer", Type("signed"))
            return _UNSIGNED if "u" in node.value.lower() else _SIGNED
        if isinstance(node, c_ast.ID):
            if node.name in ("true", "false"):
                return _BOOL
            return self.scope.get(node.name) or self.unit.globals.get(node.name, _SIGNED)
        if isinstance(node, c_ast.BinaryOp):
            if node.op in _RELATIONAL:
                return _BOOL
            left, right = self.etype(node.left), self.etype(node.right)
            if node.op in ("<<", ">>"):
                return left
            for kind in ("pointer", "array"):
                if left.kind == kind or right.kind == kind:
                    return left if left.kind == kind else right
            for t in (_FLOAT, _UNSIGNED):
                if t in (left, right):
                    return t
            return _SIGNED
        if isinstance(node, c_ast.UnaryOp):
            if node.op == "!":
                return _BOOL
            if node.op == "sizeof":
                return _UNSIGNED
            inner = self.etype(node.expr)
            if node.op == "&":
                return Type("pointer", inner)
            if node.op == "*":
                return inner.of if isinstance(inner.of, Type) else _SIGNED
            return inner
        if isinstance(node, c_ast.TernaryOp):
            return self.etype(node.iftrue)
        if isinstance(node, c_ast.FuncCall):
            fn = self.etype(node.name)
            return fn.of if fn.kind == "function" and isinstance(fn.of, Type) else _SIGNED
        if isinstance(node, c_ast.ArrayRef):
            base = self.etype(node.name)
            return base.of if isinstance(base.of, Type) else _SIGNED
        if isinstance(node, c_ast.StructRef):
            base = self.etype(node.name)
            if node.type == "->":
                base = base.of if isinstance(base.of, Type) else base
            members = self.unit.structs.get(base.of if isinstance(base.of, str) else "", {})
            member = members.get(node.field.name)
            return self.unit.type_of(member) if member is not None else _SIGNED
        if isinstance(node, c_ast.Cast):
            return self.unit.type_of(node.to_type.type)
        if isinstance(node, c_ast.Assignment):
            return self.etype(node.lvalue)
        if isinstance(node, c_ast.ExprList):
            return self.etype(node.exprs[-1])
        return Type("void")

    def boolean(self, node: c_ast.Node, rule: str) -> None:
        if node is not None and self.etype(node) != _BOOL:
            self.report(node, rule)

    def not_boolean(self, node: c_ast.Node) -> None:
        if self.etype(node) == _BOOL:
            self.report(node, "10.1")

    def unsigned(self, node: c_ast.Node, shift_count: bool = False) -> None:
        t = self.etype(node)
        # MISRA 10.1's exception: a non-negative signed constant may be a shift's count
        if shift_count and isinstance(node, c_ast.Constant) and t == _SIGNED:
            return
        if t != _UNSIGNED:
            self.report(node, "10.1")

    def assigned(self, node: c_ast.Node, target: Type, value: c_ast.Node | None) -> None:
        if value is None or isinstance(value, c_ast.InitList):
            return
        if (target == _BOOL) != (self.etype(value) == _BOOL):
            self.report(node, "10.3")

    def side_effect_free(self, node: c_ast.Node) -> None:
        for n in _walk(node):
            if isinstance(n, c_ast.Assignment) or (
                    isinstance(n, c_ast.UnaryOp) and n.op in _SIDE_EFFECT_UNARY) or (
                    isinstance(n, c_ast.FuncCall) and not (
                        isinstance(n.name, c_ast.ID) and self.unit.pure(n.name.name))):
                self.report(node, "13.5")
                return

    # -- the visitor
    def visit_FuncDef(self, node: c_ast.FuncDef) -> None:
        self.scope = {}
        self.returns = self.unit.type_of(node.decl.type.type)
        args = node.decl.type.args.params if node.decl.type.args else []
        for p in args:
            if isinstance(p, c_ast.Decl) and p.name:
                self.scope[p.name] = self.unit.type_of(p.type)
        self.generic_visit(node.body)

    def visit_Decl(self, node: c_ast.Decl) -> None:
        if node.name:
            self.scope[node.name] = self.unit.type_of(node.type)
            self.assigned(node, self.scope[node.name], node.init)
        self.generic_visit(node)

    def visit_Return(self, node: c_ast.Return) -> None:
        if node.expr is not None:
            self.assigned(node, self.returns, node.expr)
        self.generic_visit(node)

    def visit_Assignment(self, node: c_ast.Assignment) -> None:
        target = self.etype(node.lvalue)
        if node.op == "=":
            self.assigned(node, target, node.rvalue)
        elif node.op[:-1] in _BITWISE:
            self.unsigned(node.lvalue)
            self.unsigned(node.rvalue, shift_count=node.op in ("<<=", ">>="))
        else:
            self.not_boolean(node.lvalue)
            self.not_boolean(node.rvalue)
        self.generic_visit(node)

    def visit_BinaryOp(self, node: c_ast.BinaryOp) -> None:
        if node.op in ("&&", "||"):
            self.boolean(node.left, "10.1")
            self.boolean(node.right, "10.1")
            self.side_effect_free(node.right)
        elif node.op in _BITWISE:
            self.unsigned(node.left)
            self.unsigned(node.right, shift_count=node.op in ("<<", ">>"))
        elif node.op in _ARITHMETIC:
            self.not_boolean(node.left)
            self.not_boolean(node.right)
        self.generic_visit(node)

    def visit_UnaryOp(self, node: c_ast.UnaryOp) -> None:
        if node.op == "!":
            self.boolean(node.expr, "10.1")
        elif node.op == "~":
            self.unsigned(node.expr)
        elif node.op in ("-", "+", *_SIDE_EFFECT_UNARY):
            self.not_boolean(node.expr)
        self.generic_visit(node)

    def visit_TernaryOp(self, node: c_ast.TernaryOp) -> None:
        self.boolean(node.cond, "10.1")
        self.generic_visit(node)

    def _controlling(self, node: c_ast.Node) -> None:
        self.boolean(node.cond, "14.4")
        self.generic_visit(node)

    visit_If = visit_While = visit_DoWhile = visit_For = _controlling

    def visit_Switch(self, node: c_ast.Switch) -> None:
        items = node.stmt.block_items or [] if isinstance(node.stmt, c_ast.Compound) else []
        for clause in items:
            if isinstance(clause, (c_ast.Case, c_ast.Default)) and clause.stmts and not \
                    isinstance(clause.stmts[-1], c_ast.Break):
                self.report(clause, "16.3")
        self.generic_visit(node)


def _preprocess(source: Path, include: Path, defines: tuple[str, ...], *flags: str) -> str:
    with tempfile.TemporaryDirectory() as fake:
        for name, text in _FAKE.items():
            (Path(fake) / name).write_text(text)
        run = subprocess.run(["gcc", "-E", "-std=c99", "-nostdinc", f"-I{fake}", f"-I{include}",
                              *defines, *flags, str(source)], capture_output=True, text=True,
                             check=False)
    if run.returncode != 0:
        raise RuntimeError(f"{source}: the preprocessor failed: {run.stderr[-2000:]}")
    return run.stdout


_NAMED = (c_ast.Decl, c_ast.Typedef, c_ast.Enumerator, c_ast.Struct, c_ast.Union, c_ast.Enum)


def _declared(ast: c_ast.FileAST) -> set[str]:
    """Every identifier the unit declares after preprocessing: objects, functions, parameters,
    typedefs, tags, members and enumeration constants."""
    names = set()
    for node in _walk(ast):
        if isinstance(node, _NAMED) and node.name:
            names.add(node.name)
    return names


# What the stand-ins declare (their directives aside): the standard's names, not the unit's.
_STANDARD = _declared(c_parser.CParser().parse("".join(
    line + "\n" for text in _FAKE.values() for line in text.splitlines()
    if not line.startswith("#"))))


def _macro_clashes(source: Path, include: Path, defines: tuple[str, ...],
                   ast: c_ast.FileAST) -> list[Finding]:
    """Rule 5.5 in this configuration: a macro defined that names an identifier the unit
    declares after preprocessing (the standard's own headers' names aside)."""
    def names(text: str) -> set[str]:
        return {line.split()[1].split("(")[0] for line in text.splitlines()
                if line.startswith("#define ")}
    builtin = names(_preprocess(Path("/dev/null"), include, defines, "-dM", "-x", "c"))
    ours = names(_preprocess(source, include, defines, "-dM")) - builtin - {"NULL"}
    found = []
    for name in sorted(ours & (_declared(ast) - _STANDARD)):
        where, line = source.name, 0
        for path in (source, *include.glob("*.h")):
            for k, text in enumerate(path.read_text().splitlines(), 1):
                if text.lstrip().startswith("#define") and text.split()[1].split("(")[0] == name:
                    where, line = path.name, k
        found.append(Finding(where, line, "5.5"))
    return found


def check_source(source: Path, include: Path, defines: tuple[str, ...] = ()) -> list[Finding]:
    """Every finding in one source (and the header it includes), in one configuration."""
    ast = c_parser.CParser().parse(_preprocess(source, include, defines), filename=str(source))
    checker = _Checker(_Unit(ast))
    checker.visit(ast)
    return checker.found + _macro_clashes(source, include, defines, ast)


def check_folder(folder: Path, defines: tuple[str, ...] = ()) -> list[Finding]:
    """Every finding in a generated folder's sources."""
    return [f for src in sorted(folder.glob("*.c")) for f in check_source(src, folder, defines)]
