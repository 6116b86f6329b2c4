//! insta snapshots of the generated derivatives of each thesis model and term: the transposed
//! Jacobian products and fused kernels as emitted (formatted), so that any change in the
//! generated code is reviewed. Model parameters are runtime values, so one snapshot covers
//! every parameter set; the values of the HMDV products under the AR.Drone (3.49) and DJI
//! (3.55) sets are snapshotted as numbers.

mod support;

use denmpc_problems::models::Hmdv;

/// The formatted functions `names` of component `component`'s expansion.
fn functions(component: &str, names: &[&str]) -> String {
    let (kind, tokens) = support::component_source(component);
    let file: syn::File = syn::parse2(denmpc_dsl::expand(kind, tokens)).expect("expansion parses");
    let mut items = Vec::new();
    for item in file.items {
        let syn::Item::Impl(imp) = item else { continue };
        if imp.trait_.is_some() {
            continue;
        }
        for it in imp.items {
            if let syn::ImplItem::Fn(f) = it
                && names.contains(&f.sig.ident.to_string().as_str())
            {
                items.push(syn::Item::Verbatim(quote_fn(f)));
            }
        }
    }
    assert_eq!(items.len(), names.len(), "{component}: functions {names:?}");
    prettyplease_unparse(items)
}

fn quote_fn(f: syn::ImplItemFn) -> proc_macro2::TokenStream {
    let syn::ImplItemFn {
        attrs,
        vis,
        sig,
        block,
        ..
    } = f;
    let attrs = attrs.iter();
    quote::quote!(#(#attrs)* #vis #sig #block)
}

fn prettyplease_unparse(items: Vec<syn::Item>) -> String {
    let tokens: proc_macro2::TokenStream = items.into_iter().map(|i| quote::quote!(#i)).collect();
    denmpc_codegen::pretty(tokens)
}

const AGENT_FNS: &[&str] = &["dynamics_dx_t", "dynamics_du_t", "stage_gradient"];

#[test]
fn hmdv_3_40() {
    insta::assert_snapshot!(functions("Hmdv", AGENT_FNS));
}

#[test]
fn rhmy_3_27() {
    insta::assert_snapshot!(functions("Rhmy", AGENT_FNS));
}

#[test]
fn rhmdv_3_37() {
    insta::assert_snapshot!(functions("Rhmdv", AGENT_FNS));
}

#[test]
fn physical_euler_3_14() {
    insta::assert_snapshot!(functions("PhysicalEuler", AGENT_FNS));
}

#[test]
fn physical_quat_3_18() {
    insta::assert_snapshot!(functions("PhysicalQuat", AGENT_FNS));
}

#[test]
fn muav_end_effector_6_8_6_10() {
    insta::assert_snapshot!(functions(
        "EndEffectorTracking",
        &["stage_cost_dx", "stage_gradient"]
    ));
}

#[test]
fn sensor_cone_5_71_5_74() {
    insta::assert_snapshot!(functions("SensorCone", &["stage_cost_dx"]));
}

#[test]
fn collision_avoidance_sigmoid_5_55() {
    insta::assert_snapshot!(functions("ObstacleAvoidance", &["stage_cost_dx"]));
    insta::assert_snapshot!(
        "collision_avoidance_pair_7_45",
        functions("CollisionAvoidancePair", &["stage_gradient"])
    );
}

/// (df/dx)^T lambda and (df/du)^T lambda of the HMDV at a fixed point under both parameter
/// sets: the identified parameters enter the generated code as runtime values.
#[test]
fn hmdv_products_under_ardrone_and_dji_parameters() {
    let x = [0.1, -0.2, 1.5, 0.8, 0.6, 0.3, -0.4, 0.2, 0.5];
    let u = [0.5, -0.25, 0.1, 0.7];
    let lambda = [1.0, -1.0, 0.5, 0.25, -0.5, 2.0, 1.5, -0.75, 0.3];
    let mut out = String::new();
    for (name, p) in [
        ("ar_drone_3_49", Hmdv::DEFAULT_PARAMS),
        ("dji_m100_3_55", Hmdv::PARAMS_DJI_M100),
    ] {
        let mut fx = [0.0; Hmdv::NX];
        let mut fu = [0.0; Hmdv::NU];
        Hmdv::dynamics_dx_t(0.0, &x, &u, &p, &lambda, &mut fx);
        Hmdv::dynamics_du_t(0.0, &x, &u, &p, &lambda, &mut fu);
        out.push_str(&format!(
            "{name}\n  (df/dx)^T lambda = {fx:?}\n  (df/du)^T lambda = {fu:?}\n"
        ));
    }
    insta::assert_snapshot!(out);
}
