//! The language's validation rules, one line per case: the source of a component and the one
//! error message it must give (or none). Compile-error rendering is tested with trybuild in
//! the workspace's `tests/ui`.

use denmpc_dsl::{Kind, check_source};

const AGENT_HEAD: &str = "state x, v; control u; param k = 2;";

/// Checks that `body` (inside `pub struct A { .. }`) gives exactly one error containing `expect`.
#[track_caller]
fn fails(kind: Kind, body: &str, expect: &str) {
    let src = format!("pub struct A {{ {body} }}");
    match check_source(kind, &src) {
        Ok(_) => panic!("expected an error containing {expect:?} for:\n{src}"),
        Err(messages) => {
            assert_eq!(
                messages.len(),
                1,
                "one mistake, one error; got {messages:#?}"
            );
            assert!(
                messages[0].contains(expect),
                "message {:?} lacks {expect:?}",
                messages[0]
            );
        }
    }
}

#[track_caller]
fn agent_fails(body: &str, expect: &str) {
    fails(Kind::Agent, &format!("{AGENT_HEAD} {body}"), expect);
}

#[track_caller]
fn passes(kind: Kind, body: &str) {
    let src = format!("pub struct A {{ {body} }}");
    if let Err(m) = check_source(kind, &src) {
        panic!("unexpected errors {m:#?} for:\n{src}");
    }
}

#[test]
fn valid_components() {
    passes(
        Kind::Agent,
        "state x, v; control u; dynamics { x = v, v = u }",
    );
    passes(
        Kind::Agent,
        "state x, v; control u; param k = 2, w = [1, 2];
         let e = [x, v] - w; let f = |a, b| a * b;
         dynamics = [v, f(k, u)];
         stage_cost = quad(e, k) + sq(u); final_cost = norm2(e);
         inequality lim: u * u <= 1, barrier(weight = 1e-3);
         equality pin: x == 0;",
    );
    passes(
        Kind::Coupling,
        "agent i { state x, y; } agent j { state x, y; control u; }
         param d = 1;
         #[acts_on(i)] stage_cost = sq(norm([i.x - j.x, i.y - j.y]) - d);
         inequality lim: j.u <= 1, sigmoid(kappa_a = 5);",
    );
    passes(
        Kind::Constraint,
        "control u; inequality lim: sq(u) <= 1, auxiliary(reward = 1e-3);",
    );
}

#[test]
fn unknown_names() {
    agent_fails(
        "dynamics { x = vv, v = u }",
        "unknown name `vv`; did you mean `v`?",
    );
    agent_fails(
        "dynamics { x = v, v = u } stage_cost = frob(x);",
        "unknown function `frob`",
    );
    agent_fails(
        "dynamics { x = v, v = u, y = 1 }",
        "`dynamics`: unknown state `y`",
    );
    fails(
        Kind::Coupling,
        "agent i { state x; } agent j { state x; } stage_cost = sq(i.x - j.zz);",
        "coupling `A`: agent `j` has no state or control `zz` (declared: x)",
    );
    fails(
        Kind::Coupling,
        "agent i { state x; } agent j { state x; } stage_cost = sq(i.x - k.x);",
        "`k` is not an agent of this coupling",
    );
}

#[test]
fn duplicate_and_reserved_names() {
    agent_fails(
        "param x = 1; dynamics { x = v, v = u }",
        "`x` is already declared as a state",
    );
    agent_fails(
        "control v2, v2; dynamics { x = v, v = u }",
        "`v2` is already declared as a control",
    );
    agent_fails(
        "param t = 1; dynamics { x = v, v = u }",
        "`t` is reserved (time)",
    );
    agent_fails(
        "let u = 2; dynamics { x = v, v = u }",
        "`u` is already declared as a control",
    );
    agent_fails(
        "dynamics { x = v, v = u, x = 1 }",
        "state `x` has two equations",
    );
    agent_fails(
        "dynamics { x = v, v = u } inequality a: u <= 1, barrier(); inequality a: u >= -1, barrier();",
        "constraint `a` is defined twice",
    );
}

#[test]
fn dynamics_rules() {
    agent_fails(
        "dynamics { x = v }",
        "`dynamics` has 1 equation but the agent has 2 states: no equation for `v`",
    );
    agent_fails(
        "dynamics = [v, u, 0];",
        "`dynamics` has 3 entries but the agent has 2 states",
    );
    agent_fails(
        "dynamics { x = v, k = u }",
        "`k` is a parameter, not a state",
    );
    agent_fails(
        "dynamics { x = v, v = [u, u] }",
        "the derivative of `v` must be a scalar",
    );
    agent_fails("", "an agent needs `dynamics { .. }`");
    fails(
        Kind::Agent,
        "control u; dynamics = [];",
        "an agent needs at least one `state`",
    );
    fails(
        Kind::Constraint,
        "state x; dynamics { x = 1 }",
        "a constraint has no dynamics",
    );
}

#[test]
fn shapes() {
    agent_fails(
        "dynamics { x = v, v = u } stage_cost = [x, v];",
        "`stage_cost` must be a scalar, but this is a vector of length 2",
    );
    agent_fails(
        "dynamics { x = v, v = u } stage_cost = norm([x, v] + [1, 2, 3]);",
        "`+` of vectors of different lengths (2 and 3)",
    );
    agent_fails(
        "dynamics { x = v, v = u } stage_cost = [x, v][2];",
        "index 2 out of bounds for length 2",
    );
    agent_fails(
        "dynamics { x = v, v = u } stage_cost = [x, v][k];",
        "indices must be integer literals",
    );
    agent_fails(
        "dynamics { x = v, v = u } stage_cost = sum([[1, 0], [0, 1]] * [x, v, u]);",
        "cannot multiply a 2x2 matrix by a vector of length 3",
    );
    agent_fails(
        "dynamics { x = v, v = u } stage_cost = atan2(x);",
        "`atan2` takes 2 arguments, found 1",
    );
    agent_fails(
        "let f = |a| a; dynamics { x = v, v = f(u, u) }",
        "`f` takes 1 argument, found 2",
    );
    agent_fails(
        "dynamics { x = v, v = u } stage_cost = quad([x, v], [1, 2, 3]);",
        "`quad(v, w)` needs weights w of the length of v (2)",
    );
}

#[test]
fn expressions_the_engine_cannot_differentiate() {
    agent_fails(
        "dynamics { x = v, v = floor(u) }",
        "`floor` cannot be differentiated",
    );
    agent_fails(
        "dynamics { x = v, v = u } stage_cost = x ^ 2;",
        "`^` is bitwise XOR",
    );
    agent_fails(
        "dynamics { x = v, v = if u > 0.0 { u } else { 0.0 } }",
        "conditionals are not differentiable",
    );
    agent_fails(
        "dynamics { x = v, v = pow(u, x) }",
        "the exponent of `pow` must be a constant",
    );
    agent_fails(
        "dynamics { x = v, v = u % 2.0 }",
        "`%` is not differentiable",
    );
}

#[test]
fn constraint_rules() {
    agent_fails(
        "dynamics { x = v, v = u } inequality a: u <= 1, penalty(q = 1);",
        "unknown handling `penalty`",
    );
    agent_fails(
        "dynamics { x = v, v = u } inequality a: u <= 1, barrier(wieght = 1);",
        "`barrier` has no option `wieght` (options: weight, delta)",
    );
    agent_fails(
        "dynamics { x = v, v = u } inequality a: u < 1, barrier();",
        "strict comparisons are not distinguished",
    );
    agent_fails(
        "dynamics { x = v, v = u } inequality a: u + 1, barrier();",
        "must have the form `a <= b` or `a >= b`",
    );
    agent_fails(
        "dynamics { x = v, v = u } equality a: u <= 1;",
        "must have the form `a == b`",
    );
    agent_fails(
        "dynamics { x = v, v = u } inequality a: u <= 1, barrier(weight = -1);",
        "option `weight` must be positive",
    );
    agent_fails(
        "dynamics { x = v, v = u } final_cost = sq(u);",
        "`final_cost` depends on control `u`",
    );
    agent_fails(
        "dynamics { x = v, v = u } stage_cost = x < 1;",
        "comparisons are only allowed",
    );
}

#[test]
fn parameters() {
    agent_fails(
        "param w = x; dynamics { x = v, v = u }",
        "`x` is a state and cannot appear in a constant",
    );
    agent_fails(
        "param_set s { kk = 1 } dynamics { x = v, v = u }",
        "parameter set `s`: unknown parameter `kk`",
    );
    agent_fails(
        "param_set s { k = [1, 2] } dynamics { x = v, v = u }",
        "`k` has 1 entries, this value has 2",
    );
    agent_fails(
        "param_set s { x = 1 } dynamics { x = v, v = u }",
        "`x` is a state, not a parameter",
    );
}

#[test]
fn couplings() {
    fails(
        Kind::Coupling,
        "agent i { state x; } stage_cost = sq(i.x);",
        "a coupling needs exactly two agents",
    );
    fails(
        Kind::Coupling,
        "state x; agent i { state x; } agent j { state x; }",
        "a coupling declares states and controls per agent",
    );
    fails(
        Kind::Coupling,
        "agent i { state x; } agent j { state x; } #[acts_on(k)] stage_cost = sq(i.x - j.x);",
        "`#[acts_on(k)]` names no agent of this coupling",
    );
    fails(
        Kind::Agent,
        "state x; #[acts_on(i)] dynamics { x = 1 }",
        "`#[acts_on(..)]` is only allowed in couplings",
    );
    fails(
        Kind::Constraint,
        "agent i { state x; }",
        "`agent i { .. }` declares a side of a coupling",
    );
    fails(
        Kind::Constraint,
        "state x;",
        "defines no cost and no constraint",
    );
    fails(
        Kind::Coupling,
        "agent i { state x, x; } agent j { state x; } stage_cost = 0;",
        "agent `i` declares `x` twice",
    );
}

#[test]
fn one_mistake_gives_one_error() {
    // A failed `let` poisons its name silently: uses of `e` add no further error.
    agent_fails(
        "let e = [x, v] + [1, 2, 3]; dynamics { x = e[0], v = e[1] } stage_cost = norm2(e);",
        "`+` of vectors of different lengths",
    );
}

#[test]
fn raw_identifiers_name_what_they_spell() {
    // `r#type` is the state `type` (constant STATE_TYPE), as `r#type` names `type` in Rust.
    let src = "pub struct A { state x, r#type; control r#move; param r#loop = 1;
               param_set r#fast { r#loop = 2 }
               dynamics { x = r#type, r#type = r#loop * r#move }
               inequality r#in: r#move <= 1, barrier(); }";
    let m = check_source(Kind::Agent, src).expect("raw identifiers are names");
    let names: Vec<&str> = m.sides[0].states.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(names, ["x", "type"]);
    assert_eq!(m.sides[0].controls[0].name, "move");
    let params: Vec<&str> = m.params.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(params, ["loop", "in.weight", "in.delta"]);
    assert_eq!(m.param_sets[0].0, "fast");
    assert_eq!(m.inequalities[0].name, "in");
    agent_fails(
        "state r#x; dynamics { x = v, v = u }",
        "`x` is already declared as a state",
    );
    fails(
        Kind::Coupling,
        "agent i { state x; } agent r#i { state x; } stage_cost = sq(i.x);",
        "agent `i` is declared twice",
    );
}

#[test]
fn names_that_give_the_same_constant() {
    agent_fails(
        "state X; dynamics { x = v, v = u, X = 0 } stage_cost = sq(X);",
        "state `X` gives the constant `STATE_X`, which state `x` already gives",
    );
    agent_fails(
        "param K = 1; dynamics { x = v, v = K * u }",
        "parameter `K` gives the constant `P_K`, which parameter `k` already gives",
    );
    // Parameter before the inequality, and after it: refused at the second in source order.
    agent_fails(
        "param lim_weight = 1; dynamics { x = v, v = u } inequality lim: u <= 1, barrier();",
        "option `weight` of inequality `lim` gives the constant `P_LIM_WEIGHT`, which \
         parameter `lim_weight` already gives",
    );
    agent_fails(
        "dynamics { x = v, v = u } inequality lim: u <= 1, barrier(); param lim_weight = 1;",
        "parameter `lim_weight` gives the constant `P_LIM_WEIGHT`, which option `weight` of \
         inequality `lim` already gives",
    );
    agent_fails(
        "dynamics { x = v, v = u } inequality lim: u <= 1, barrier(); \
         inequality LIM: u >= -1, barrier();",
        "option `weight` of inequality `LIM` gives the constant `P_LIM_WEIGHT`, which option \
         `weight` of inequality `lim` already gives",
    );
    agent_fails(
        "param_set fast { k = 3 } param_set FAST { k = 1 } dynamics { x = v, v = u }",
        "parameter set `FAST` gives the constant `PARAMS_FAST`, which parameter set `fast` \
         already gives",
    );
    // Controls and states have their own prefixes: `x` and control `X` do not collide.
    passes(Kind::Agent, "state x; control X; dynamics { x = X }");
}

#[test]
fn constants_must_be_finite() {
    agent_fails(
        "param floor = ln(0); dynamics { x = v, v = u }",
        "this constant expression evaluates to -inf; constants must be finite numbers",
    );
    agent_fails(
        "dynamics { x = v, v = u + sqrt(-1) }",
        "this constant expression evaluates to NaN",
    );
    agent_fails(
        "param c = [1, 2] / 0; dynamics { x = v, v = u }",
        "this constant expression evaluates to inf",
    );
    agent_fails(
        "dynamics { x = v, v = u * exp(1000) }",
        "this constant expression evaluates to inf",
    );
    agent_fails(
        "dynamics { x = v, v = pow(u, 1 / 0) }",
        "this constant expression evaluates to inf",
    );
    agent_fails(
        "dynamics { x = v, v = u / 0 }",
        "division by zero: this divisor is the constant 0",
    );
    agent_fails(
        "dynamics { x = v, v = [u, x] / [1, k - k] }",
        "division by zero",
    );
    agent_fails(
        "dynamics { x = v, v = pow(u, 1e300) }",
        "the exponent of `pow` is 1e300; its magnitude must be at most 1024",
    );
    agent_fails(
        "param w = []; dynamics { x = v, v = u }",
        "parameter `w` has no entries",
    );
    agent_fails(
        "param w = [0; 100000000000]; dynamics { x = v, v = u }",
        "the repeat count 100000000000 is larger than 4096",
    );
    agent_fails(
        "dynamics { x = v, v = u } inequality a: u <= 1, barrier(weight = 1 / 0);",
        "this constant expression evaluates to inf",
    );
    // Finite constants the engine leaves unfolded are numbers (here an option).
    passes(
        Kind::Agent,
        "state x; control u; dynamics { x = u } \
         inequality a: u <= 1, sigmoid(kappa_a = sig(1e200, 1e200) * 5);",
    );
}

#[test]
fn wording_names_the_rule() {
    agent_fails(
        "param phase = sin(t); dynamics { x = v, v = u }",
        "`t` is reserved (time) and cannot appear in a constant",
    );
    agent_fails(
        "param n = sum(states); dynamics { x = v, v = u }",
        "`states` is reserved (the state vector) and cannot appear in a constant",
    );
    agent_fails(
        "dynamics { x = v, v = u } inequality lim: u <= 1, barrier(); stage_cost = lim.weight;",
        "`lim.weight` is no value here: `.` reads a state or control of an agent of a coupling \
         (`i.x`); inequality options like `lim.weight` are runtime parameters",
    );
    agent_fails(
        "dynamics { x = v, v = u } stage_cost = q.x;",
        "`q.x` is no value here",
    );
    fails(
        Kind::Coupling,
        "agent a { state x; } agent b { state x; } stage_cost = sq(a.x - c.x);",
        "`c` is not an agent of this coupling (its agents are `a` and `b`)",
    );
    fails(
        Kind::Coupling,
        "agent i { state x; } agent i { state y; } stage_cost = sq(i.x);",
        "agent `i` is declared twice; the two agents of a coupling have different names",
    );
    fails(
        Kind::Coupling,
        "agent i { state x; } agent j { state x; } param d = i.x; stage_cost = sq(i.x - d);",
        "`i.x` is a state of an agent and cannot appear in a constant",
    );
}

#[test]
fn one_mistake_gives_one_error_everywhere() {
    // A closure body is lowered at every call; its mistake is reported at the first.
    agent_fails(
        "let f = |a| a * kk; dynamics { x = f(v), v = f(u) } stage_cost = f(x);",
        "unknown name `kk`",
    );
    // A failed default poisons its parameter (no "unknown name" at its uses or in a set).
    agent_fails(
        "param gain = frob(1); param_set fast { gain = 2 } dynamics { x = v, v = gain * u }",
        "unknown function `frob`",
    );
    // A refused declaration poisons its name, even a built-in one.
    agent_fails(
        "state states; dynamics { x = v, v = u, states = 0 } stage_cost = sq(states);",
        "`states` is reserved",
    );
    agent_fails(
        "state X; dynamics { x = v, v = u, X = 0 } stage_cost = X;",
        "gives the constant `STATE_X`",
    );
    fails(
        Kind::Coupling,
        "agent i { state x; } agent j { state x; } agent k { state x; }
         stage_cost = sq(i.x - j.x - k.x);",
        "a coupling has exactly two agents",
    );
    fails(
        Kind::Coupling,
        "state x; agent i { state x; } agent j { state x; } stage_cost = sq(i.x - x);",
        "a coupling declares states and controls per agent",
    );
    fails(
        Kind::Constraint,
        "agent i { state x; } stage_cost = sq(i.x);",
        "`agent i { .. }` declares a side of a coupling",
    );
    // A failed option keeps its default; the inequality still exists (no "no constraint").
    fails(
        Kind::Constraint,
        "control u; inequality a: u <= 1, barrier(weight = -1);",
        "option `weight` must be positive",
    );
}

#[test]
fn more_wording() {
    agent_fails(
        "dynamics { x = v, v = u } stage_cost = x.powi();",
        "`.powi(..)` takes 1 argument besides its receiver, found 0",
    );
    agent_fails(
        "dynamics { x = v, v = u } stage_cost = x.sin(1);",
        "`.sin(..)` takes 0 arguments besides its receiver, found 1",
    );
    agent_fails(
        "dynamics { x = v, v = u } stage_cost = sum([[1, 2], 3]);",
        "this entry is a scalar among vectors",
    );
    // One mistake, one error: the second block, not the equations the first lacks.
    agent_fails(
        "dynamics { x = v } dynamics { v = u }",
        "`dynamics` is defined twice",
    );
    // The wrong kind of definition is one mistake, reported at its first item.
    fails(
        Kind::Agent,
        "state x; control u; agent i { state x; } agent j { state x; } dynamics { x = u }",
        "`agent i { .. }` declares a side of a coupling",
    );
    fails(
        Kind::Coupling,
        "state x; control u; agent i { state x; } agent j { state x; } stage_cost = sq(i.x);",
        "a coupling declares states and controls per agent",
    );
}
