//! Fuzzing of both expanders (`denmpc_dsl::expand`, `denmpc_dsl::fixed::expand`): mutated token
//! streams of every definition in `problems/` (the `agent!`, `constraint!`, `coupling!` and
//! `ocp!` invocations of `problems/src`, read at run time) and random bodies from a small
//! grammar, under `catch_unwind`. Every input must expand without a panic into tokens that parse
//! as Rust items (an expansion that does not parse would be a compiler error of its own).
//!
//! Fixed seed, `DENMPC_FUZZ_CASES` cases (default 20,000); `DENMPC_FUZZ_SEED` changes the seed,
//! `DENMPC_FUZZ_PARSE_EVERY` how often an expansion is also parsed (default every 16th input).
//! A failure prints the input, the expander and the panic message.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;
use std::time::Instant;

use denmpc_dsl::Kind;
use proc_macro2::{Delimiter, Group, Ident, Literal, Punct, Spacing, Span, TokenStream, TokenTree};

/// xorshift64*: deterministic, dependency-free randomness.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
    fn chance(&mut self, percent: usize) -> bool {
        self.below(100) < percent
    }
    fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }
}

/// A token tree that is easy to mutate (proc-macro2's trees are immutable in place).
#[derive(Clone)]
enum Tok {
    Ident(String),
    Punct(char, Spacing),
    Lit(String),
    Group(Delimiter, Vec<Tok>),
}

fn to_toks(ts: TokenStream) -> Vec<Tok> {
    ts.into_iter()
        .map(|tt| match tt {
            TokenTree::Ident(i) => Tok::Ident(i.to_string()),
            TokenTree::Punct(p) => Tok::Punct(p.as_char(), p.spacing()),
            TokenTree::Literal(l) => Tok::Lit(l.to_string()),
            TokenTree::Group(g) => Tok::Group(g.delimiter(), to_toks(g.stream())),
        })
        .collect()
}

fn to_stream(toks: &[Tok]) -> TokenStream {
    toks.iter()
        .map(|t| -> TokenTree {
            match t {
                Tok::Ident(s) => match s.strip_prefix("r#") {
                    Some(raw) => Ident::new_raw(raw, Span::call_site()).into(),
                    None => Ident::new(s, Span::call_site()).into(),
                },
                Tok::Punct(c, sp) => Punct::new(*c, *sp).into(),
                Tok::Lit(s) => s
                    .parse::<Literal>()
                    .unwrap_or_else(|_| Literal::i64_unsuffixed(0))
                    .into(),
                Tok::Group(d, inner) => Group::new(*d, to_stream(inner)).into(),
            }
        })
        .collect()
}

/// Identifiers a mutation may put anywhere: the DSL's keywords and built-ins, its functions
/// and methods, common names, raw identifiers, case variants and Rust keywords.
const IDENTS: &[&str] = &[
    "state",
    "control",
    "param",
    "param_set",
    "agent",
    "let",
    "dynamics",
    "stage_cost",
    "final_cost",
    "equality",
    "inequality",
    "barrier",
    "auxiliary",
    "sigmoid",
    "weight",
    "delta",
    "reward",
    "nu_min",
    "kappa_h",
    "kappa_a",
    "acts_on",
    "doc",
    "states",
    "controls",
    "t",
    "pi",
    "sin",
    "cos",
    "tan",
    "tanh",
    "exp",
    "ln",
    "sqrt",
    "abs",
    "atan2",
    "sig",
    "pow",
    "sq",
    "dot",
    "norm",
    "norm2",
    "quad",
    "sum",
    "cross",
    "transpose",
    "powi",
    "powf",
    "norm_squared",
    "floor",
    "min",
    "x",
    "X",
    "y",
    "v",
    "u",
    "U",
    "ux",
    "i",
    "j",
    "k",
    "a",
    "b",
    "lim",
    "lim_weight",
    "LIM",
    "fast",
    "FAST",
    "q",
    "r",
    "r#type",
    "r#x",
    "r#i",
    "r#states",
    "r#t",
    "r#loop",
    "struct",
    "pub",
    "crate",
    "if",
    "else",
    "match",
    "fn",
    "Self",
    "self",
    "on",
    "coupling",
    "constraint",
    "String",
    "Rhmy",
    "Hmdv",
    "FormationDistance",
    "InputLimitsBarrier",
    "ß",
    "SS",
    "é",
    "_",
    "__",
    "_x",
    "x_des",
    "u_des",
];

const LITERALS: &[&str] = &[
    "0",
    "0.0",
    "1",
    "2",
    "3",
    "0.5",
    "1e-3",
    "1e300",
    "1e-300",
    "1e308",
    "1e400",
    "1024",
    "1025",
    "4096",
    "4097",
    "100000000000",
    "99999999999999999999999",
    "2147483648",
    "3.14",
    "1u8",
    "1f32",
    "1_000",
    "0x10",
    "\"s\"",
    "'c'",
    "b\"x\"",
    "true",
];

const PUNCTS: &[char] = &[
    '+', '-', '*', '/', '%', '^', '<', '>', '=', ',', ';', ':', '.', '!', '&', '|', '#', '?', '@',
];

fn random_tok(rng: &mut Rng) -> Tok {
    match rng.below(4) {
        0 | 1 => Tok::Ident(rng.pick(IDENTS).to_string()),
        2 => Tok::Punct(
            *rng.pick(PUNCTS),
            if rng.chance(30) {
                Spacing::Joint
            } else {
                Spacing::Alone
            },
        ),
        _ => Tok::Lit(rng.pick(LITERALS).to_string()),
    }
}

/// The token list at a random depth (following groups), to mutate in place.
fn random_list<'a>(toks: &'a mut Vec<Tok>, rng: &mut Rng) -> &'a mut Vec<Tok> {
    let groups: Vec<usize> = toks
        .iter()
        .enumerate()
        .filter(|(_, t)| matches!(t, Tok::Group(..)))
        .map(|(k, _)| k)
        .collect();
    if groups.is_empty() || rng.chance(25) {
        return toks;
    }
    let k = *rng.pick(&groups);
    match &mut toks[k] {
        Tok::Group(_, inner) => random_list(inner, rng),
        _ => unreachable!("filtered to groups"),
    }
}

fn subtree(toks: &[Tok], rng: &mut Rng) -> Vec<Tok> {
    if toks.is_empty() {
        return Vec::new();
    }
    let a = rng.below(toks.len());
    let b = (a + 1 + rng.below(6)).min(toks.len());
    toks[a..b].to_vec()
}

fn mutate(toks: &mut Vec<Tok>, donors: &[Vec<Tok>], rng: &mut Rng) {
    let list = random_list(toks, rng);
    let n = list.len();
    let k = rng.below(n.max(1));
    match rng.below(12) {
        0 if n > 0 => {
            list.remove(k);
        }
        1 if n > 0 => {
            let t = list[k].clone();
            list.insert(k, t);
        }
        2 if n > 1 => list.swap(k, (k + 1) % n),
        3 => {
            let t = Tok::Ident(rng.pick(IDENTS).to_string());
            if n > 0 && matches!(list[k], Tok::Ident(_)) {
                list[k] = t;
            } else {
                list.insert(k.min(n), t);
            }
        }
        4 => {
            let t = Tok::Lit(rng.pick(LITERALS).to_string());
            if n > 0 && matches!(list[k], Tok::Lit(_)) {
                list[k] = t;
            } else {
                list.insert(k.min(n), t);
            }
        }
        5 => list.insert(k.min(n), random_tok(rng)),
        6 if n > 0 => {
            if let Tok::Punct(..) = list[k] {
                list[k] = Tok::Punct(*rng.pick(PUNCTS), Spacing::Alone);
            } else {
                list.insert(k, Tok::Punct(*rng.pick(PUNCTS), Spacing::Alone));
            }
        }
        7 if n > 0 => {
            // Change, empty, unwrap or add a group.
            let delims = [
                Delimiter::Brace,
                Delimiter::Bracket,
                Delimiter::Parenthesis,
                Delimiter::None,
            ];
            match list[k].clone() {
                Tok::Group(_, inner) => match rng.below(3) {
                    0 => list[k] = Tok::Group(*rng.pick(&delims), inner),
                    1 => list[k] = Tok::Group(*rng.pick(&delims), Vec::new()),
                    _ => {
                        list.remove(k);
                        for (o, t) in inner.into_iter().enumerate() {
                            list.insert(k + o, t);
                        }
                    }
                },
                t => list[k] = Tok::Group(*rng.pick(&delims), vec![t]),
            }
        }
        8 => {
            // Splice a piece of another definition here.
            let donor = rng.pick(donors);
            let piece = subtree(donor, rng);
            for (o, t) in piece.into_iter().enumerate() {
                list.insert(k.min(n) + o, t);
            }
        }
        9 if n > 0 => list.truncate(k),
        10 if n > 0 => {
            // Negate or nest a literal or name: `-x`, `(x)`, `x.sin()`.
            let t = list[k].clone();
            match rng.below(3) {
                0 => list.insert(k, Tok::Punct('-', Spacing::Alone)),
                1 => list[k] = Tok::Group(Delimiter::Parenthesis, vec![t]),
                _ => {
                    list.insert(k + 1, Tok::Punct('.', Spacing::Alone));
                    list.insert(k + 2, Tok::Ident(rng.pick(IDENTS).to_string()));
                    list.insert(k + 3, Tok::Group(Delimiter::Parenthesis, Vec::new()));
                }
            }
        }
        _ => {
            let piece = subtree(list, rng);
            for (o, t) in piece.into_iter().enumerate() {
                list.insert(k.min(n) + o, t);
            }
        }
    }
}

/// Every `agent!`, `constraint!`, `coupling!` and `ocp!` invocation in the `.rs` files under
/// `dir`, anywhere in the token tree (items, functions, modules), with its kind.
fn definitions(dir: &Path, out: &mut Vec<(String, TokenStream)>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .expect("problems/src is readable")
        .map(|e| e.expect("directory entry").path())
        .collect();
    entries.sort();
    for path in entries {
        if path.is_dir() {
            definitions(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            let text = std::fs::read_to_string(&path).expect("source is readable");
            let ts: TokenStream = text.parse().expect("problems sources tokenize");
            invocations(ts, out);
        }
    }
}

fn invocations(ts: TokenStream, out: &mut Vec<(String, TokenStream)>) {
    let tts: Vec<TokenTree> = ts.into_iter().collect();
    for (k, tt) in tts.iter().enumerate() {
        match tt {
            TokenTree::Ident(i)
                if ["agent", "constraint", "coupling", "ocp"].contains(&i.to_string().as_str()) =>
            {
                if let (Some(TokenTree::Punct(p)), Some(TokenTree::Group(g))) =
                    (tts.get(k + 1), tts.get(k + 2))
                    && p.as_char() == '!'
                {
                    out.push((i.to_string(), g.stream()));
                }
            }
            TokenTree::Group(g) => invocations(g.stream(), out),
            _ => {}
        }
    }
}

/// A random expression of the DSL (and some that are not): names, literals, operators, calls,
/// arrays, matrices, indexing, closures' calls, method calls.
fn expr(rng: &mut Rng, names: &[String], depth: usize) -> String {
    let leaf = |rng: &mut Rng| -> String {
        match rng.below(6) {
            0..=2 => names[rng.below(names.len())].clone(),
            3 => rng.pick(LITERALS).to_string(),
            4 => rng
                .pick(&["states", "controls", "t", "pi", "i.x", "j.y", "f"])
                .to_string(),
            _ => format!("{}", rng.below(5)),
        }
    };
    if depth == 0 || rng.chance(25) {
        return leaf(rng);
    }
    let d = depth - 1;
    match rng.below(10) {
        0 | 1 => {
            let op = rng.pick(&["+", "-", "*", "/", "%", "^", "<=", "=="]);
            format!("{} {op} {}", expr(rng, names, d), expr(rng, names, d))
        }
        2 => format!("-({})", expr(rng, names, d)),
        3 | 4 => {
            let f = rng.pick(&[
                "sin",
                "cos",
                "tan",
                "tanh",
                "exp",
                "ln",
                "sqrt",
                "abs",
                "sq",
                "norm",
                "norm2",
                "sum",
                "transpose",
                "atan2",
                "sig",
                "pow",
                "dot",
                "quad",
                "cross",
                "floor",
                "f",
                "g",
                "frob",
            ]);
            let n = 1 + rng.below(3);
            let args: Vec<String> = (0..n).map(|_| expr(rng, names, d)).collect();
            format!("{f}({})", args.join(", "))
        }
        5 => {
            let n = rng.below(4);
            let items: Vec<String> = (0..n).map(|_| expr(rng, names, d)).collect();
            format!("[{}]", items.join(", "))
        }
        6 => {
            let rows = 1 + rng.below(3);
            let cols = 1 + rng.below(3);
            let m: Vec<String> = (0..rows)
                .map(|_| {
                    let r: Vec<String> = (0..cols).map(|_| expr(rng, names, d)).collect();
                    format!("[{}]", r.join(", "))
                })
                .collect();
            format!("[{}]", m.join(", "))
        }
        7 => {
            let idx = rng.pick(&["0", "1", "2", "0..2", "1..", "..1", "5", "x"]);
            format!("({})[{idx}]", expr(rng, names, d))
        }
        8 => {
            let m = rng.pick(&["sin", "powi", "powf", "norm_squared", "sqrt", "abs"]);
            let arg = if m.starts_with("pow") {
                rng.pick(LITERALS).to_string()
            } else {
                String::new()
            };
            format!("({}).{m}({arg})", expr(rng, names, d))
        }
        _ => format!(
            "[{}; {}]",
            expr(rng, names, d),
            rng.pick(&["0", "1", "3", "4097"])
        ),
    }
}

/// A random definition body: declarations, definitions and constraints in random order, with
/// random names (some colliding, raw or reserved) and expressions.
fn random_body(rng: &mut Rng, kind: &str) -> String {
    let pool = [
        "x",
        "y",
        "v",
        "u",
        "w",
        "X",
        "k",
        "k2",
        "r#type",
        "states",
        "lim_weight",
        "q",
        "a",
        "b",
    ];
    let mut names: Vec<String> = (0..1 + rng.below(5))
        .map(|_| rng.pick(&pool).to_string())
        .collect();
    let mut items = Vec::new();
    let n_items = 1 + rng.below(8);
    for _ in 0..n_items {
        let e = |rng: &mut Rng, names: &[String]| {
            let depth = 1 + rng.below(3);
            expr(rng, names, depth)
        };
        let item = match rng.below(14) {
            0 => format!("state {};", names.join(", ")),
            1 => format!("control {};", rng.pick(&names)),
            2 => {
                let n = rng.pick(&pool).to_string();
                names.push(n.clone());
                format!("param {n} = {};", e(rng, &names))
            }
            3 => format!(
                "param_set {} {{ {} = {} }}",
                rng.pick(&["fast", "FAST"]),
                rng.pick(&names),
                e(rng, &names)
            ),
            4 => format!(
                "agent {} {{ state {}; control {}; }}",
                rng.pick(&["i", "j", "k", "r#i"]),
                rng.pick(&names),
                rng.pick(&names)
            ),
            5 => format!("let {} = {};", rng.pick(&names), e(rng, &names)),
            6 => format!("let f = |a| {};", e(rng, &names)),
            7 => {
                let eqs: Vec<String> = names
                    .iter()
                    .map(|n| format!("{n} = {}", e(rng, &names)))
                    .collect();
                format!("dynamics {{ {} }}", eqs.join(", "))
            }
            8 => format!("dynamics = {};", e(rng, &names)),
            9 => format!("stage_cost = {};", e(rng, &names)),
            10 => format!("final_cost = {};", e(rng, &names)),
            11 => format!(
                "equality {}: {} == {};",
                rng.pick(&["c", "lim"]),
                e(rng, &names),
                e(rng, &names)
            ),
            12 => format!(
                "#[acts_on({})] stage_cost = {};",
                rng.pick(&["i", "j", "k"]),
                e(rng, &names)
            ),
            _ => {
                let m = rng.pick(&["barrier", "auxiliary", "sigmoid", "penalty"]);
                let o = rng.pick(&[
                    "weight", "delta", "reward", "nu_min", "kappa_h", "kappa_a", "q",
                ]);
                format!(
                    "inequality {}: {} <= {}, {m}({o} = {});",
                    rng.pick(&["lim", "LIM", "c"]),
                    e(rng, &names),
                    e(rng, &names),
                    e(rng, &names)
                )
            }
        };
        items.push(item);
    }
    if kind == "ocp" {
        let tys = [
            "Rhmy",
            "String",
            "FormationDistance",
            "a::b::C",
            "InputLimitsBarrier",
        ];
        let mut entries = Vec::new();
        for _ in 0..1 + rng.below(5) {
            entries.push(match rng.below(3) {
                0 => format!("agent {}: {};", rng.pick(&pool), rng.pick(&tys)),
                1 => format!("constraint {} on {};", rng.pick(&tys), rng.pick(&pool)),
                _ => format!(
                    "coupling {}({}, {});",
                    rng.pick(&tys),
                    rng.pick(&pool),
                    rng.pick(&pool)
                ),
            });
        }
        return format!("pub struct F {{ {} }}", entries.join(" "));
    }
    format!("pub struct A {{ {} }}", items.join(" "))
}

fn kind_of(word: &str) -> Option<Kind> {
    match word {
        "agent" => Some(Kind::Agent),
        "constraint" => Some(Kind::Constraint),
        "coupling" => Some(Kind::Coupling),
        _ => None,
    }
}

/// Runs one expander on `input`: `Err` with a message if it panics or its output is not Rust,
/// else whether it expanded without a compile error.
fn run(
    expander: &str,
    kind: Option<Kind>,
    input: &TokenStream,
    parse: bool,
) -> Result<bool, String> {
    let input = input.clone();
    let out = catch_unwind(AssertUnwindSafe(|| match kind {
        Some(k) => denmpc_dsl::expand(k, input),
        None => denmpc_dsl::fixed::expand(input),
    }));
    match out {
        Ok(ts) => {
            // The errors come first: `::core::compile_error! { .. }`.
            let clean = !ts
                .clone()
                .into_iter()
                .take(8)
                .any(|t| t.to_string() == "compile_error");
            if parse {
                syn::parse2::<syn::File>(ts)
                    .map_err(|e| format!("{expander}: the expansion is not Rust items: {e}"))?;
            }
            Ok(clean)
        }
        Err(payload) => {
            let msg = payload
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            Err(format!("{expander} panicked: {msg}"))
        }
    }
}

/// One input in this many also has its expansions parsed as Rust (parsing costs several times
/// the expansion); `DENMPC_FUZZ_PARSE_EVERY=1` parses all.
const PARSE_EVERY: usize = 16;

#[test]
fn expanders_never_panic_on_mutated_or_random_definitions() {
    let cases: usize = std::env::var("DENMPC_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20_000);
    let seed: u64 = std::env::var("DENMPC_FUZZ_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0x0005_eed0_fd51);
    let parse_every: usize = std::env::var("DENMPC_FUZZ_PARSE_EVERY")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(PARSE_EVERY)
        .max(1);
    let mut defs = Vec::new();
    definitions(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../problems/src"),
        &mut defs,
    );
    assert!(
        defs.len() >= 20,
        "found only {} definitions in problems/src",
        defs.len()
    );
    for word in ["agent", "constraint", "coupling", "ocp"] {
        assert!(
            defs.iter().any(|(w, _)| w == word),
            "no `{word}!` in problems/src"
        );
    }
    let donors: Vec<Vec<Tok>> = defs.iter().map(|(_, ts)| to_toks(ts.clone())).collect();
    // Silence the panic messages of the inputs that would panic (collected below).
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let mut rng = Rng(seed | 1);
    let mut failures: Vec<String> = Vec::new();
    let mut expanded_ok = 0usize;
    let start = Instant::now();
    for case in 0..cases {
        // Three in four inputs mutate a problems/ definition, the rest are random bodies.
        let (word, input) = if case % 4 != 3 {
            let k = rng.below(defs.len());
            let mut toks = donors[k].clone();
            for _ in 0..1 + rng.below(3) {
                mutate(&mut toks, &donors, &mut rng);
            }
            (defs[k].0.clone(), to_stream(&toks))
        } else {
            let word = *rng.pick(&["agent", "constraint", "coupling", "ocp"]);
            let body = random_body(&mut rng, word);
            let ts: TokenStream = body.parse().expect("random bodies tokenize");
            (word.to_string(), ts)
        };
        // The expander of the definition's kind, and the other kind of expander.
        let kind = kind_of(&word)
            .unwrap_or_else(|| *rng.pick(&[Kind::Agent, Kind::Constraint, Kind::Coupling]));
        let own = if word == "ocp" { None } else { Some(kind) };
        let other = if word == "ocp" { Some(kind) } else { None };
        for (expander, k) in [("own", own), ("other", other)] {
            let name = match k {
                Some(k) => format!("denmpc_dsl::expand({k:?})"),
                None => "denmpc_dsl::fixed::expand".to_string(),
            };
            match run(&name, k, &input, case % parse_every == 0) {
                Ok(true) => expanded_ok += usize::from(expander == "own"),
                Ok(false) => {}
                Err(e) => failures.push(format!("case {case}: {e}\ninput: {input}")),
            }
        }
    }
    let elapsed = start.elapsed();
    std::panic::set_hook(hook);
    println!(
        "{cases} inputs ({} definitions of problems/ mutated, random bodies), both expanders \
         each, {expanded_ok} without errors, every {parse_every}th parsed: {:.1} s, {} failures",
        defs.len(),
        elapsed.as_secs_f64(),
        failures.len()
    );
    assert!(
        failures.is_empty(),
        "{} of {cases} inputs failed; the first:\n{}",
        failures.len(),
        failures
            .iter()
            .take(5)
            .cloned()
            .collect::<Vec<_>>()
            .join("\n\n")
    );
}
