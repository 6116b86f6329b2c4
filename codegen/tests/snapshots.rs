//! Snapshots of emitted code and of simplified expressions.
//!
//! The emitted-code snapshots (`tests/snapshots/*.snap`) are committed: review them like code.
//! To accept an intended change, run with `INSTA_UPDATE=always` (or `cargo insta review`) and
//! review the diff; CI runs with `INSTA_UPDATE=no` and never accepts new snapshots silently.
//!
//! The simplification rules are checked one line per case in the style of egg's tests: an
//! S-expression built through the simplifying constructors, and the S-expression it becomes.

#[path = "common/models.rs"]
mod models;

use denmpc_codegen::{Func, Function, Graph, Id, VectorId, pretty};

fn emit(g: &Graph, functions: &[Function]) -> String {
    pretty(g.emit_functions(functions).expect("emits"))
}

// ---------------------------------------------------------------------------------------------
// Small expressions.

/// A polynomial and its gradient: powers, merged coefficients, shared temporaries.
#[test]
fn polynomial() {
    let mut g = Graph::new();
    let xv = g.vector("x", 2);
    let [x, y] = [g.var(xv, 0), g.var(xv, 1)];
    // 3 x^3 - 2 x y + y^2 + 1
    let three = g.constant(3.0);
    let x3 = g.powi(x, 3);
    let a = g.mul(three, x3);
    let xy = g.mul(x, y);
    let two = g.constant(2.0);
    let b = g.mul(two, xy);
    let y2 = g.powi(y, 2);
    let one = g.constant(1.0);
    let s = g.sub(a, b);
    let s = g.add(s, y2);
    let p = g.add(s, one);
    let grad = g.gradient(p, &[x, y]);
    let code = emit(
        &g,
        &[
            Function::new("polynomial", &[xv]).returns(p),
            Function::new("polynomial_grad", &[xv]).output("out", grad),
        ],
    );
    insta::assert_snapshot!("polynomial", code);
}

/// A quotient and its gradient: partials stay quotients (`-g n / b`), not reciprocals.
#[test]
fn quotient() {
    let mut g = Graph::new();
    let xv = g.vector("x", 2);
    let [x, y] = [g.var(xv, 0), g.var(xv, 1)];
    // (x + y) / (x y - 1)
    let num = g.add(x, y);
    let xy = g.mul(x, y);
    let one = g.constant(1.0);
    let den = g.sub(xy, one);
    let q = g.div(num, den);
    let grad = g.gradient(q, &[x, y]);
    let code = emit(
        &g,
        &[Function::new("quotient_grad", &[xv])
            .output("out", grad)
            .returns(q)],
    );
    insta::assert_snapshot!("quotient", code);
}

/// The gradient of the distance between two points, with its guarded division.
#[test]
fn norm_gradient() {
    let mut g = Graph::new();
    let p1 = g.vector("p1", 3);
    let p2 = g.vector("p2", 3);
    let (a, b) = (g.vars(p1), g.vars(p2));
    let d: Vec<Id> = a.iter().zip(&b).map(|(&x, &y)| g.sub(x, y)).collect();
    let dist = g.norm(&d);
    let wrt: Vec<Id> = a.iter().chain(&b).copied().collect();
    let grad = g.gradient(dist, &wrt);
    let code = emit(
        &g,
        &[Function::new("distance_grad", &[p1, p2])
            .doc("Gradient of |p1 - p2| with respect to (p1, p2); 0 where p1 = p2.")
            .output("out", grad)],
    );
    insta::assert_snapshot!("norm_gradient", code);
}

/// The thesis's sigmoid sig(c, a) = 1 / (1 + exp(-a c)) and its gradient.
#[test]
fn sigmoid() {
    let mut g = Graph::new();
    let xv = g.vector("x", 2);
    let [c, a] = [g.var(xv, 0), g.var(xv, 1)];
    let s = g.sig(c, a);
    let grad = g.gradient(s, &[c, a]);
    let code = emit(
        &g,
        &[Function::new("sig_grad", &[xv])
            .output("out", grad)
            .returns(s)],
    );
    insta::assert_snapshot!("sigmoid", code);
}

/// atan2 and its gradient, guarded at the origin.
#[test]
fn atan2() {
    let mut g = Graph::new();
    let xv = g.vector("x", 2);
    let [x, y] = [g.var(xv, 0), g.var(xv, 1)];
    let angle = g.atan2(y, x);
    let grad = g.gradient(angle, &[x, y]);
    let code = emit(
        &g,
        &[Function::new("angle_grad", &[xv])
            .output("out", grad)
            .returns(angle)],
    );
    insta::assert_snapshot!("atan2", code);
}

/// Two outputs of one function share a temporary (`sin(x) cos(y)` is computed once).
#[test]
fn bundle_shares_temporaries() {
    let mut g = Graph::new();
    let xv = g.vector("x", 2);
    let t = g.scalar("t");
    let [x, y] = [g.var(xv, 0), g.var(xv, 1)];
    let s = g.sin(x);
    let c = g.cos(y);
    let sc = g.mul(s, c);
    let first = g.mul(t, sc);
    let e = g.exp(sc);
    let second = g.add(e, y);
    let tv = g.find_vector("t").unwrap();
    let zero = g.constant(0.0);
    let code = emit(
        &g,
        &[Function::new("bundle", &[tv, xv])
            .output("first", vec![first])
            .accumulate("second", vec![second, zero])],
    );
    assert_eq!(code.matches(".sin()").count(), 1);
    insta::assert_snapshot!("bundle", code);
}

// ---------------------------------------------------------------------------------------------
// The HMDV model (3.40).

fn hmdv_function(name: &str) -> String {
    let (mut g, m) = models::hmdv();
    let functions = models::atomic_functions(&mut g, &m);
    let (f, _) = functions
        .into_iter()
        .find(|(f, _)| f.name == name)
        .unwrap_or_else(|| panic!("no function {name}"));
    emit(&g, &[f])
}

/// (df/dx)^T lambda of the HMDV dynamics, generated as the gradient of lambda^T f.
#[test]
fn hmdv_dynamics_dx_t_lambda() {
    insta::assert_snapshot!(
        "hmdv_dynamics_dx_t_lambda",
        hmdv_function("dynamics_dx_t_lambda")
    );
}

/// (df/du)^T lambda of the HMDV dynamics.
#[test]
fn hmdv_dynamics_du_t_lambda() {
    insta::assert_snapshot!(
        "hmdv_dynamics_du_t_lambda",
        hmdv_function("dynamics_du_t_lambda")
    );
}

/// The fused stage kernel: dH/dx and dH/du of H = L + lambda^T f, accumulated.
#[test]
fn hmdv_stage_kernel() {
    insta::assert_snapshot!("hmdv_stage_kernel", hmdv_function("stage_kernel"));
}

// ---------------------------------------------------------------------------------------------
// Simplification rules, one line per case.

/// Builds an S-expression through the simplifying constructors. Atoms: numbers and `x[i]`,
/// `y[i]` (`i < 3`); `+` and `*` take two or more operands (folded left to right).
struct Parser<'g> {
    g: &'g mut Graph,
    vectors: [VectorId; 2],
}

impl Parser<'_> {
    fn parse(&mut self, src: &str) -> Id {
        let spaced = src.replace('(', " ( ").replace(')', " ) ");
        let mut tokens = spaced.split_whitespace().peekable();
        let id = self.expr(&mut tokens);
        assert!(tokens.next().is_none(), "trailing input in `{src}`");
        id
    }

    fn expr<'a>(&mut self, tokens: &mut std::iter::Peekable<impl Iterator<Item = &'a str>>) -> Id {
        let token = tokens.next().expect("unexpected end of input");
        if token != "(" {
            return self.atom(token);
        }
        let op = tokens.next().expect("operator");
        // Integer and real exponents are literal numbers, not expressions.
        if op == "powi" || op == "powf" {
            let a = self.expr(tokens);
            let e: f64 = tokens.next().expect("exponent").parse().expect("number");
            assert_eq!(tokens.next(), Some(")"));
            return if op == "powi" {
                self.g.powi(a, e as i32)
            } else {
                self.g.powf(a, e)
            };
        }
        let mut args = Vec::new();
        while tokens.peek() != Some(&")") {
            args.push(self.expr(tokens));
        }
        tokens.next();
        let g = &mut *self.g;
        let unary = |name: &str| match name {
            "sqrt" => Some(Func::Sqrt),
            "exp" => Some(Func::Exp),
            "ln" => Some(Func::Ln),
            "sin" => Some(Func::Sin),
            "cos" => Some(Func::Cos),
            "tan" => Some(Func::Tan),
            "tanh" => Some(Func::Tanh),
            "abs" => Some(Func::Abs),
            "sign" => Some(Func::Sign),
            "logistic" => Some(Func::Logistic),
            _ => None,
        };
        match (op, args.as_slice()) {
            ("+", [first, rest @ ..]) => rest.iter().fold(*first, |acc, &b| g.add(acc, b)),
            ("*", [first, rest @ ..]) => rest.iter().fold(*first, |acc, &b| g.mul(acc, b)),
            ("-", &[a, b]) => g.sub(a, b),
            ("/", &[a, b]) => g.div(a, b),
            ("neg", &[a]) => g.neg(a),
            ("atan2", &[y, x]) => g.atan2(y, x),
            ("sig", &[c, a]) => g.sig(c, a),
            (f, &[a]) if unary(f).is_some() => g.func(unary(f).unwrap(), a),
            _ => panic!("cannot parse `({op} ...)` with {} operands", args.len()),
        }
    }

    fn atom(&mut self, token: &str) -> Id {
        if let Ok(c) = token.parse::<f64>() {
            return self.g.constant(c);
        }
        let (name, index) = token
            .strip_suffix(']')
            .and_then(|t| t.split_once('['))
            .unwrap_or_else(|| panic!("unknown atom `{token}`"));
        let v = match name {
            "x" => self.vectors[0],
            "y" => self.vectors[1],
            _ => panic!("unknown vector `{name}`"),
        };
        self.g.var(v, index.parse().expect("index"))
    }
}

/// `src` simplifies to `expect`, or the mismatch is reported.
fn check(src: &str, expect: &str) -> Option<String> {
    let mut g = Graph::new();
    let vectors = [g.vector("x", 3), g.vector("y", 3)];
    // Variables exist before any expression, in order: canonical operand order is by id.
    for v in vectors {
        g.vars(v);
    }
    let id = Parser { g: &mut g, vectors }.parse(src);
    let got = g.sexpr(id).to_string();
    (got != expect).then(|| format!("{src}\n  expected {expect}\n  got      {got}"))
}

#[test]
fn simplification_rules() {
    let cases = [
        // Identities.
        ("(+ x[0] 0)", "x[0]"),
        ("(+ 0 x[0])", "x[0]"),
        ("(- x[0] 0)", "x[0]"),
        ("(- 0 x[0])", "(neg x[0])"),
        ("(* x[0] 1)", "x[0]"),
        ("(* 1 x[0])", "x[0]"),
        ("(* x[0] 0)", "0"),
        ("(* 0 (exp x[0]))", "0"),
        ("(- x[0] x[0])", "0"),
        ("(- (sin x[0]) (sin x[0]))", "0"),
        ("(/ x[0] x[0])", "1"),
        ("(/ 0 x[0])", "0"),
        ("(neg (neg x[0]))", "x[0]"),
        ("(* -1 x[0])", "(neg x[0])"),
        // Constant folding; never into a non-finite constant.
        ("(+ 2 3)", "5"),
        ("(* 2 (+ 1 3))", "8"),
        ("(- 1 (* 2 3))", "-5"),
        ("(/ 3 4)", "0.75"),
        ("(sqrt 4)", "2"),
        ("(powi 2 10)", "1024"),
        ("(atan2 0 1)", "0"),
        ("(/ 1 0)", "(/ 1 0)"),
        ("(ln 0)", "(ln 0)"),
        ("(sqrt -1)", "(sqrt -1)"),
        // Merged coefficients; constants to the front.
        ("(+ (* 2 x[0]) (* 3 x[0]))", "(* 5 x[0])"),
        ("(- (* 2 x[0]) (* 3 x[0]))", "(neg x[0])"),
        ("(+ x[0] x[0])", "(* 2 x[0])"),
        ("(- x[0] (* 3 x[0]))", "(* -2 x[0])"),
        ("(* 2 (* 3 x[0]))", "(* 6 x[0])"),
        ("(* (* 2 x[0]) (* 3 x[1]))", "(* 6 (* x[0] x[1]))"),
        ("(/ x[0] 4)", "(* 0.25 x[0])"),
        ("(/ (* 6 x[0]) x[1])", "(* 6 (/ x[0] x[1]))"),
        ("(+ 1 (+ 2 x[0]))", "(+ 3 x[0])"),
        ("(+ (+ x[0] 2) 1)", "(+ 3 x[0])"),
        ("(- x[0] 3)", "(+ -3 x[0])"),
        ("(- 5 (+ 2 x[0]))", "(- 3 x[0])"),
        // Repeated factors into powers.
        ("(* x[0] x[0])", "(powi x[0] 2)"),
        ("(* x[0] x[0] x[0])", "(powi x[0] 3)"),
        ("(* (powi x[0] 2) (powi x[0] 3))", "(powi x[0] 5)"),
        ("(/ (powi x[0] 3) x[0])", "(powi x[0] 2)"),
        ("(/ x[0] (powi x[0] 3))", "(powi x[0] -2)"),
        ("(* x[0] (powi x[0] -1))", "1"),
        // Powers.
        ("(powi x[0] 0)", "1"),
        ("(powi x[0] 1)", "x[0]"),
        ("(powi (powi x[0] 2) 3)", "(powi x[0] 6)"),
        ("(powi (powi x[0] -1) -1)", "x[0]"),
        ("(powi (sqrt x[0]) 2)", "x[0]"),
        ("(powi (sqrt x[0]) 4)", "(powi x[0] 2)"),
        ("(powi (abs x[0]) 2)", "(powi x[0] 2)"),
        ("(powi (neg x[0]) 2)", "(powi x[0] 2)"),
        ("(powi (neg x[0]) 3)", "(neg (powi x[0] 3))"),
        ("(powi (* 2 x[0]) 2)", "(* 4 (powi x[0] 2))"),
        ("(powf x[0] 2)", "(powi x[0] 2)"),
        ("(powf x[0] 0.5)", "(sqrt x[0])"),
        ("(powf x[0] 1.5)", "(powf x[0] 1.5)"),
        ("(powf 4 1.5)", "8"),
        // Functions.
        ("(sqrt (powi x[0] 2))", "(abs x[0])"),
        ("(ln (exp x[0]))", "x[0]"),
        ("(exp (ln x[0]))", "x[0]"),
        ("(abs (neg x[0]))", "(abs x[0])"),
        ("(abs (* -3 x[0]))", "(* 3 (abs x[0]))"),
        ("(abs (abs x[0]))", "(abs x[0])"),
        ("(abs (exp x[0]))", "(exp x[0])"),
        ("(abs (powi x[0] 2))", "(powi x[0] 2)"),
        ("(cos (neg x[0]))", "(cos x[0])"),
        ("(sin (neg x[0]))", "(neg (sin x[0]))"),
        ("(tanh (neg x[0]))", "(neg (tanh x[0]))"),
        ("(sign (neg x[0]))", "(neg (sign x[0]))"),
        ("(sig x[0] 2)", "(logistic (* 2 x[0]))"),
        // Negations move outwards.
        ("(+ x[0] (neg x[1]))", "(- x[0] x[1])"),
        ("(+ (neg x[0]) x[1])", "(- x[1] x[0])"),
        ("(- x[0] (neg x[1]))", "(+ x[0] x[1])"),
        ("(- (neg x[0]) x[1])", "(neg (+ x[0] x[1]))"),
        ("(neg (- x[0] x[1]))", "(- x[1] x[0])"),
        ("(neg (* 2 x[0]))", "(* -2 x[0])"),
        ("(* (neg x[0]) x[1])", "(neg (* x[0] x[1]))"),
        ("(/ (neg x[0]) x[1])", "(neg (/ x[0] x[1]))"),
        ("(/ x[0] (neg x[1]))", "(neg (/ x[0] x[1]))"),
        // Cancellation against one summand.
        ("(- (+ x[0] x[1]) x[1])", "x[0]"),
        ("(- (+ x[0] x[1]) x[0])", "x[1]"),
        ("(- x[0] (+ x[0] x[1]))", "(neg x[1])"),
        // Canonical operand order: constants first, then by id (creation order).
        ("(* x[1] x[0])", "(* x[0] x[1])"),
        ("(+ x[1] 2)", "(+ 2 x[1])"),
        ("(* y[0] 3)", "(* 3 y[0])"),
        ("(+ (+ x[0] x[1]) x[2])", "(+ (+ x[0] x[1]) x[2])"),
        ("(+ x[2] (+ x[0] x[1]))", "(+ (+ x[0] x[1]) x[2])"),
    ];
    let failures: Vec<String> = cases
        .iter()
        .filter_map(|(src, expect)| check(src, expect))
        .collect();
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

#[test]
fn argument_names_of_temporaries_are_refused() {
    let mut g = denmpc_codegen::Graph::new();
    let v = g.vector("t3", 1);
    let x = g.var(v, 0);
    let y = g.sin(x);
    let f = denmpc_codegen::Function::new("f", &[v]).returns(y);
    let err = g.emit_function(&f).unwrap_err();
    assert_eq!(
        err.to_string(),
        "function `f`: argument name `t3` is reserved for temporaries"
    );
    // `t` alone (time) and names merely starting with t are fine.
    let w = g.vector("theta", 1);
    let z = g.var(w, 0);
    assert!(
        g.emit_function(&denmpc_codegen::Function::new("h", &[w]).returns(z))
            .is_ok()
    );
}
