//! Units of states and controls (`state x [m], v [m/s];`): carried into the model as written,
//! `""` where none is declared; a malformed unit is one error at its token.

use denmpc_dsl::{Kind, check_source};

fn units(src: &str) -> (Vec<String>, Vec<String>) {
    let m = check_source(Kind::Agent, src).unwrap_or_else(|e| panic!("{e:#?}"));
    let side = &m.sides[0];
    (
        side.states.iter().map(|n| n.unit.clone()).collect(),
        side.controls.iter().map(|n| n.unit.clone()).collect(),
    )
}

#[test]
fn units_are_carried_as_written() {
    let (s, c) = units(
        "pub struct A { state x [m], v [m/s], w [rad / s^2], q; control u [N m], k [1/s];
         dynamics { x = v, v = u, w = k, q = 0 } }",
    );
    assert_eq!(s, ["m", "m/s", "rad/s^2", ""]);
    assert_eq!(c, ["N m", "1/s"]);
    let (s, c) = units("pub struct A { state x; control u; dynamics { x = u } }");
    assert_eq!((s, c), (vec![String::new()], vec![String::new()]));
}

#[track_caller]
fn malformed(decl: &str, expect: &str) {
    let src = format!("pub struct A {{ {decl} control u; dynamics {{ x = u }} }}");
    match check_source(Kind::Agent, &src) {
        Ok(_) => panic!("`{decl}` was accepted"),
        Err(messages) => {
            assert_eq!(messages.len(), 1, "one mistake, one error: {messages:#?}");
            assert!(
                messages[0].contains(expect),
                "{:?} lacks {expect:?}",
                messages[0]
            );
        }
    }
}

#[test]
fn malformed_units_are_one_error() {
    malformed("state x [m, s];", "`,` is not allowed in a unit");
    malformed("state x [\"m\"];", "is not allowed in a unit");
    malformed("state x [1.5 m];", "`1.5` is not allowed in a unit");
    malformed("state x [];", "empty unit");
}
