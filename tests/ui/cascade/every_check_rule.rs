// Every failing case of macros/dsl/tests/check.rs, compiled: each definition gives exactly one
// error, and `main` uses every type through the runtime trait, its kind's trait and its
// constants without a follow-on error.

denmpc_macros::agent! { pub struct Ag00 { state x, v; control u; param k = 2; dynamics { x = vv, v = u } } }
denmpc_macros::agent! { pub struct Ag01 { state x, v; control u; param k = 2; dynamics { x = v, v = u } stage_cost = frob(x); } }
denmpc_macros::agent! { pub struct Ag02 { state x, v; control u; param k = 2; dynamics { x = v, v = u, y = 1 } } }
denmpc_macros::coupling! { pub struct Cp03 { agent i { state x; } agent j { state x; } stage_cost = sq(i.x - j.zz); } }
denmpc_macros::coupling! { pub struct Cp04 { agent i { state x; } agent j { state x; } stage_cost = sq(i.x - k.x); } }
denmpc_macros::agent! { pub struct Ag05 { state x, v; control u; param k = 2; param x = 1; dynamics { x = v, v = u } } }
denmpc_macros::agent! { pub struct Ag06 { state x, v; control u; param k = 2; control v2, v2; dynamics { x = v, v = u } } }
denmpc_macros::agent! { pub struct Ag07 { state x, v; control u; param k = 2; param t = 1; dynamics { x = v, v = u } } }
denmpc_macros::agent! { pub struct Ag08 { state x, v; control u; param k = 2; let u = 2; dynamics { x = v, v = u } } }
denmpc_macros::agent! { pub struct Ag09 { state x, v; control u; param k = 2; dynamics { x = v, v = u, x = 1 } } }
denmpc_macros::agent! { pub struct Ag10 { state x, v; control u; param k = 2; dynamics { x = v, v = u } inequality a: u <= 1, barrier(); inequality a: u >= -1, barrier(); } }
denmpc_macros::agent! { pub struct Ag11 { state x, v; control u; param k = 2; dynamics { x = v } } }
denmpc_macros::agent! { pub struct Ag12 { state x, v; control u; param k = 2; dynamics = [v, u, 0]; } }
denmpc_macros::agent! { pub struct Ag13 { state x, v; control u; param k = 2; dynamics { x = v, k = u } } }
denmpc_macros::agent! { pub struct Ag14 { state x, v; control u; param k = 2; dynamics { x = v, v = [u, u] } } }
denmpc_macros::agent! { pub struct Ag15 { state x, v; control u; param k = 2;  } }
denmpc_macros::agent! { pub struct Ag16 { control u; dynamics = []; } }
denmpc_macros::constraint! { pub struct Ct17 { state x; dynamics { x = 1 } } }
denmpc_macros::agent! { pub struct Ag18 { state x, v; control u; param k = 2; dynamics { x = v, v = u } stage_cost = [x, v]; } }
denmpc_macros::agent! { pub struct Ag19 { state x, v; control u; param k = 2; dynamics { x = v, v = u } stage_cost = norm([x, v] + [1, 2, 3]); } }
denmpc_macros::agent! { pub struct Ag20 { state x, v; control u; param k = 2; dynamics { x = v, v = u } stage_cost = [x, v][2]; } }
denmpc_macros::agent! { pub struct Ag21 { state x, v; control u; param k = 2; dynamics { x = v, v = u } stage_cost = [x, v][k]; } }
denmpc_macros::agent! { pub struct Ag22 { state x, v; control u; param k = 2; dynamics { x = v, v = u } stage_cost = sum([[1, 0], [0, 1]] * [x, v, u]); } }
denmpc_macros::agent! { pub struct Ag23 { state x, v; control u; param k = 2; dynamics { x = v, v = u } stage_cost = atan2(x); } }
denmpc_macros::agent! { pub struct Ag24 { state x, v; control u; param k = 2; let f = |a| a; dynamics { x = v, v = f(u, u) } } }
denmpc_macros::agent! { pub struct Ag25 { state x, v; control u; param k = 2; dynamics { x = v, v = u } stage_cost = quad([x, v], [1, 2, 3]); } }
denmpc_macros::agent! { pub struct Ag26 { state x, v; control u; param k = 2; dynamics { x = v, v = floor(u) } } }
denmpc_macros::agent! { pub struct Ag27 { state x, v; control u; param k = 2; dynamics { x = v, v = u } stage_cost = x ^ 2; } }
denmpc_macros::agent! { pub struct Ag28 { state x, v; control u; param k = 2; dynamics { x = v, v = if u > 0.0 { u } else { 0.0 } } } }
denmpc_macros::agent! { pub struct Ag29 { state x, v; control u; param k = 2; dynamics { x = v, v = pow(u, x) } } }
denmpc_macros::agent! { pub struct Ag30 { state x, v; control u; param k = 2; dynamics { x = v, v = u % 2.0 } } }
denmpc_macros::agent! { pub struct Ag31 { state x, v; control u; param k = 2; dynamics { x = v, v = u } inequality a: u <= 1, penalty(q = 1); } }
denmpc_macros::agent! { pub struct Ag32 { state x, v; control u; param k = 2; dynamics { x = v, v = u } inequality a: u <= 1, barrier(wieght = 1); } }
denmpc_macros::agent! { pub struct Ag33 { state x, v; control u; param k = 2; dynamics { x = v, v = u } inequality a: u < 1, barrier(); } }
denmpc_macros::agent! { pub struct Ag34 { state x, v; control u; param k = 2; dynamics { x = v, v = u } inequality a: u + 1, barrier(); } }
denmpc_macros::agent! { pub struct Ag35 { state x, v; control u; param k = 2; dynamics { x = v, v = u } equality a: u <= 1; } }
denmpc_macros::agent! { pub struct Ag36 { state x, v; control u; param k = 2; dynamics { x = v, v = u } inequality a: u <= 1, barrier(weight = -1); } }
denmpc_macros::agent! { pub struct Ag37 { state x, v; control u; param k = 2; dynamics { x = v, v = u } final_cost = sq(u); } }
denmpc_macros::agent! { pub struct Ag38 { state x, v; control u; param k = 2; dynamics { x = v, v = u } stage_cost = x < 1; } }
denmpc_macros::agent! { pub struct Ag39 { state x, v; control u; param k = 2; param w = x; dynamics { x = v, v = u } } }
denmpc_macros::agent! { pub struct Ag40 { state x, v; control u; param k = 2; param_set s { kk = 1 } dynamics { x = v, v = u } } }
denmpc_macros::agent! { pub struct Ag41 { state x, v; control u; param k = 2; param_set s { k = [1, 2] } dynamics { x = v, v = u } } }
denmpc_macros::agent! { pub struct Ag42 { state x, v; control u; param k = 2; param_set s { x = 1 } dynamics { x = v, v = u } } }
denmpc_macros::coupling! { pub struct Cp43 { agent i { state x; } stage_cost = sq(i.x); } }
denmpc_macros::coupling! { pub struct Cp44 { state x; agent i { state x; } agent j { state x; } } }
denmpc_macros::coupling! { pub struct Cp45 { agent i { state x; } agent j { state x; } #[acts_on(k)] stage_cost = sq(i.x - j.x); } }
denmpc_macros::agent! { pub struct Ag46 { state x; #[acts_on(i)] dynamics { x = 1 } } }
denmpc_macros::constraint! { pub struct Ct47 { agent i { state x; } } }
denmpc_macros::constraint! { pub struct Ct48 { state x; } }
denmpc_macros::coupling! { pub struct Cp49 { agent i { state x, x; } agent j { state x; } stage_cost = 0; } }
denmpc_macros::agent! { pub struct Ag50 { state x, v; control u; param k = 2; let e = [x, v] + [1, 2, 3]; dynamics { x = e[0], v = e[1] } stage_cost = norm2(e); } }
denmpc_macros::agent! { pub struct Ag51 { state x, v; control u; param k = 2; state r#x; dynamics { x = v, v = u } } }
denmpc_macros::coupling! { pub struct Cp52 { agent i { state x; } agent r#i { state x; } stage_cost = sq(i.x); } }
denmpc_macros::agent! { pub struct Ag53 { state x, v; control u; param k = 2; state X; dynamics { x = v, v = u, X = 0 } stage_cost = sq(X); } }
denmpc_macros::agent! { pub struct Ag54 { state x, v; control u; param k = 2; param K = 1; dynamics { x = v, v = K * u } } }
denmpc_macros::agent! { pub struct Ag55 { state x, v; control u; param k = 2; param lim_weight = 1; dynamics { x = v, v = u } inequality lim: u <= 1, barrier(); } }
denmpc_macros::agent! { pub struct Ag56 { state x, v; control u; param k = 2; dynamics { x = v, v = u } inequality lim: u <= 1, barrier(); param lim_weight = 1; } }
denmpc_macros::agent! { pub struct Ag57 { state x, v; control u; param k = 2; param_set fast { k = 3 } param_set FAST { k = 1 } dynamics { x = v, v = u } } }
denmpc_macros::agent! { pub struct Ag58 { state x, v; control u; param k = 2; param floor = ln(0); dynamics { x = v, v = u } } }
denmpc_macros::agent! { pub struct Ag59 { state x, v; control u; param k = 2; dynamics { x = v, v = u + sqrt(-1) } } }
denmpc_macros::agent! { pub struct Ag60 { state x, v; control u; param k = 2; param c = [1, 2] / 0; dynamics { x = v, v = u } } }
denmpc_macros::agent! { pub struct Ag61 { state x, v; control u; param k = 2; dynamics { x = v, v = u * exp(1000) } } }
denmpc_macros::agent! { pub struct Ag62 { state x, v; control u; param k = 2; dynamics { x = v, v = pow(u, 1 / 0) } } }
denmpc_macros::agent! { pub struct Ag63 { state x, v; control u; param k = 2; dynamics { x = v, v = u / 0 } } }
denmpc_macros::agent! { pub struct Ag64 { state x, v; control u; param k = 2; dynamics { x = v, v = [u, x] / [1, k - k] } } }
denmpc_macros::agent! { pub struct Ag65 { state x, v; control u; param k = 2; dynamics { x = v, v = pow(u, 1e300) } } }
denmpc_macros::agent! { pub struct Ag66 { state x, v; control u; param k = 2; param w = []; dynamics { x = v, v = u } } }
denmpc_macros::agent! { pub struct Ag67 { state x, v; control u; param k = 2; param w = [0; 100000000000]; dynamics { x = v, v = u } } }
denmpc_macros::agent! { pub struct Ag68 { state x, v; control u; param k = 2; dynamics { x = v, v = u } inequality a: u <= 1, barrier(weight = 1 / 0); } }
denmpc_macros::agent! { pub struct Ag69 { state x, v; control u; param k = 2; param phase = sin(t); dynamics { x = v, v = u } } }
denmpc_macros::agent! { pub struct Ag70 { state x, v; control u; param k = 2; param n = sum(states); dynamics { x = v, v = u } } }
denmpc_macros::agent! { pub struct Ag71 { state x, v; control u; param k = 2; dynamics { x = v, v = u } inequality lim: u <= 1, barrier(); stage_cost = lim.weight; } }
denmpc_macros::agent! { pub struct Ag72 { state x, v; control u; param k = 2; dynamics { x = v, v = u } stage_cost = q.x; } }
denmpc_macros::coupling! { pub struct Cp73 { agent a { state x; } agent b { state x; } stage_cost = sq(a.x - c.x); } }
denmpc_macros::coupling! { pub struct Cp74 { agent i { state x; } agent i { state y; } stage_cost = sq(i.x); } }
denmpc_macros::coupling! { pub struct Cp75 { agent i { state x; } agent j { state x; } param d = i.x; stage_cost = sq(i.x - d); } }
denmpc_macros::agent! { pub struct Ag76 { state x, v; control u; param k = 2; let f = |a| a * kk; dynamics { x = f(v), v = f(u) } stage_cost = f(x); } }
denmpc_macros::agent! { pub struct Ag77 { state x, v; control u; param k = 2; param gain = frob(1); param_set fast { gain = 2 } dynamics { x = v, v = gain * u } } }
denmpc_macros::agent! { pub struct Ag78 { state x, v; control u; param k = 2; state states; dynamics { x = v, v = u, states = 0 } stage_cost = sq(states); } }
denmpc_macros::agent! { pub struct Ag79 { state x, v; control u; param k = 2; state X; dynamics { x = v, v = u, X = 0 } stage_cost = X; } }
denmpc_macros::coupling! { pub struct Cp80 { agent i { state x; } agent j { state x; } agent k { state x; }
         stage_cost = sq(i.x - j.x - k.x); } }
denmpc_macros::coupling! { pub struct Cp81 { state x; agent i { state x; } agent j { state x; } stage_cost = sq(i.x - x); } }
denmpc_macros::constraint! { pub struct Ct82 { agent i { state x; } stage_cost = sq(i.x); } }
denmpc_macros::constraint! { pub struct Ct83 { control u; inequality a: u <= 1, barrier(weight = -1); } }
denmpc_macros::agent! { pub struct Ag84 { state x, v; control u; param k = 2; dynamics { x = v, v = u } stage_cost = x.powi(); } }
denmpc_macros::agent! { pub struct Ag85 { state x, v; control u; param k = 2; dynamics { x = v, v = u } stage_cost = x.sin(1); } }
denmpc_macros::agent! { pub struct Ag86 { state x, v; control u; param k = 2; dynamics { x = v, v = u } stage_cost = sum([[1, 2], 3]); } }
denmpc_macros::agent! { pub struct Ag87 { state x, v; control u; param k = 2; dynamics { x = v } dynamics { v = u } } }
denmpc_macros::agent! { pub struct Ag88 { state x; control u; agent i { state x; } agent j { state x; } dynamics { x = u } } }
denmpc_macros::coupling! { pub struct Cp89 { state x; control u; agent i { state x; } agent j { state x; } stage_cost = sq(i.x); } }

fn agent<T: denmpc::fixed::FixedAgent>(_: usize) {
    let _: Box<dyn denmpc::Component> = T::boxed();
}

fn constraint<T: denmpc::fixed::FixedConstraint>(_: usize) {
    let _: Box<dyn denmpc::Component> = T::boxed();
}

fn coupling<T: denmpc::fixed::FixedCoupling>(_: usize) {
    let _: Box<dyn denmpc::Component> = T::boxed();
}

fn main() {
    agent::<Ag00>(Ag00::NP + Ag00::NX + Ag00::NU);
    agent::<Ag01>(Ag01::NP + Ag01::NX + Ag01::NU);
    agent::<Ag02>(Ag02::NP + Ag02::NX + Ag02::NU);
    coupling::<Cp03>(Cp03::NP + Cp03::NXI + Cp03::NXJ);
    coupling::<Cp04>(Cp04::NP + Cp04::NXI + Cp04::NXJ);
    agent::<Ag05>(Ag05::NP + Ag05::NX + Ag05::NU);
    agent::<Ag06>(Ag06::NP + Ag06::NX + Ag06::NU);
    agent::<Ag07>(Ag07::NP + Ag07::NX + Ag07::NU);
    agent::<Ag08>(Ag08::NP + Ag08::NX + Ag08::NU);
    agent::<Ag09>(Ag09::NP + Ag09::NX + Ag09::NU);
    agent::<Ag10>(Ag10::NP + Ag10::NX + Ag10::NU);
    agent::<Ag11>(Ag11::NP + Ag11::NX + Ag11::NU);
    agent::<Ag12>(Ag12::NP + Ag12::NX + Ag12::NU);
    agent::<Ag13>(Ag13::NP + Ag13::NX + Ag13::NU);
    agent::<Ag14>(Ag14::NP + Ag14::NX + Ag14::NU);
    agent::<Ag15>(Ag15::NP + Ag15::NX + Ag15::NU);
    agent::<Ag16>(Ag16::NP + Ag16::NX + Ag16::NU);
    constraint::<Ct17>(Ct17::NP + Ct17::NX + Ct17::NU);
    agent::<Ag18>(Ag18::NP + Ag18::NX + Ag18::NU);
    agent::<Ag19>(Ag19::NP + Ag19::NX + Ag19::NU);
    agent::<Ag20>(Ag20::NP + Ag20::NX + Ag20::NU);
    agent::<Ag21>(Ag21::NP + Ag21::NX + Ag21::NU);
    agent::<Ag22>(Ag22::NP + Ag22::NX + Ag22::NU);
    agent::<Ag23>(Ag23::NP + Ag23::NX + Ag23::NU);
    agent::<Ag24>(Ag24::NP + Ag24::NX + Ag24::NU);
    agent::<Ag25>(Ag25::NP + Ag25::NX + Ag25::NU);
    agent::<Ag26>(Ag26::NP + Ag26::NX + Ag26::NU);
    agent::<Ag27>(Ag27::NP + Ag27::NX + Ag27::NU);
    agent::<Ag28>(Ag28::NP + Ag28::NX + Ag28::NU);
    agent::<Ag29>(Ag29::NP + Ag29::NX + Ag29::NU);
    agent::<Ag30>(Ag30::NP + Ag30::NX + Ag30::NU);
    agent::<Ag31>(Ag31::NP + Ag31::NX + Ag31::NU);
    agent::<Ag32>(Ag32::NP + Ag32::NX + Ag32::NU);
    agent::<Ag33>(Ag33::NP + Ag33::NX + Ag33::NU);
    agent::<Ag34>(Ag34::NP + Ag34::NX + Ag34::NU);
    agent::<Ag35>(Ag35::NP + Ag35::NX + Ag35::NU);
    agent::<Ag36>(Ag36::NP + Ag36::NX + Ag36::NU);
    agent::<Ag37>(Ag37::NP + Ag37::NX + Ag37::NU);
    agent::<Ag38>(Ag38::NP + Ag38::NX + Ag38::NU);
    agent::<Ag39>(Ag39::NP + Ag39::NX + Ag39::NU);
    agent::<Ag40>(Ag40::NP + Ag40::NX + Ag40::NU);
    agent::<Ag41>(Ag41::NP + Ag41::NX + Ag41::NU);
    agent::<Ag42>(Ag42::NP + Ag42::NX + Ag42::NU);
    coupling::<Cp43>(Cp43::NP + Cp43::NXI + Cp43::NXJ);
    coupling::<Cp44>(Cp44::NP + Cp44::NXI + Cp44::NXJ);
    coupling::<Cp45>(Cp45::NP + Cp45::NXI + Cp45::NXJ);
    agent::<Ag46>(Ag46::NP + Ag46::NX + Ag46::NU);
    constraint::<Ct47>(Ct47::NP + Ct47::NX + Ct47::NU);
    constraint::<Ct48>(Ct48::NP + Ct48::NX + Ct48::NU);
    coupling::<Cp49>(Cp49::NP + Cp49::NXI + Cp49::NXJ);
    agent::<Ag50>(Ag50::NP + Ag50::NX + Ag50::NU);
    agent::<Ag51>(Ag51::NP + Ag51::NX + Ag51::NU);
    coupling::<Cp52>(Cp52::NP + Cp52::NXI + Cp52::NXJ);
    agent::<Ag53>(Ag53::NP + Ag53::NX + Ag53::NU);
    agent::<Ag54>(Ag54::NP + Ag54::NX + Ag54::NU);
    agent::<Ag55>(Ag55::NP + Ag55::NX + Ag55::NU);
    agent::<Ag56>(Ag56::NP + Ag56::NX + Ag56::NU);
    agent::<Ag57>(Ag57::NP + Ag57::NX + Ag57::NU);
    agent::<Ag58>(Ag58::NP + Ag58::NX + Ag58::NU);
    agent::<Ag59>(Ag59::NP + Ag59::NX + Ag59::NU);
    agent::<Ag60>(Ag60::NP + Ag60::NX + Ag60::NU);
    agent::<Ag61>(Ag61::NP + Ag61::NX + Ag61::NU);
    agent::<Ag62>(Ag62::NP + Ag62::NX + Ag62::NU);
    agent::<Ag63>(Ag63::NP + Ag63::NX + Ag63::NU);
    agent::<Ag64>(Ag64::NP + Ag64::NX + Ag64::NU);
    agent::<Ag65>(Ag65::NP + Ag65::NX + Ag65::NU);
    agent::<Ag66>(Ag66::NP + Ag66::NX + Ag66::NU);
    agent::<Ag67>(Ag67::NP + Ag67::NX + Ag67::NU);
    agent::<Ag68>(Ag68::NP + Ag68::NX + Ag68::NU);
    agent::<Ag69>(Ag69::NP + Ag69::NX + Ag69::NU);
    agent::<Ag70>(Ag70::NP + Ag70::NX + Ag70::NU);
    agent::<Ag71>(Ag71::NP + Ag71::NX + Ag71::NU);
    agent::<Ag72>(Ag72::NP + Ag72::NX + Ag72::NU);
    coupling::<Cp73>(Cp73::NP + Cp73::NXI + Cp73::NXJ);
    coupling::<Cp74>(Cp74::NP + Cp74::NXI + Cp74::NXJ);
    coupling::<Cp75>(Cp75::NP + Cp75::NXI + Cp75::NXJ);
    agent::<Ag76>(Ag76::NP + Ag76::NX + Ag76::NU);
    agent::<Ag77>(Ag77::NP + Ag77::NX + Ag77::NU);
    agent::<Ag78>(Ag78::NP + Ag78::NX + Ag78::NU);
    agent::<Ag79>(Ag79::NP + Ag79::NX + Ag79::NU);
    coupling::<Cp80>(Cp80::NP + Cp80::NXI + Cp80::NXJ);
    coupling::<Cp81>(Cp81::NP + Cp81::NXI + Cp81::NXJ);
    constraint::<Ct82>(Ct82::NP + Ct82::NX + Ct82::NU);
    constraint::<Ct83>(Ct83::NP + Ct83::NX + Ct83::NU);
    agent::<Ag84>(Ag84::NP + Ag84::NX + Ag84::NU);
    agent::<Ag85>(Ag85::NP + Ag85::NX + Ag85::NU);
    agent::<Ag86>(Ag86::NP + Ag86::NX + Ag86::NU);
    agent::<Ag87>(Ag87::NP + Ag87::NX + Ag87::NU);
    agent::<Ag88>(Ag88::NP + Ag88::NX + Ag88::NU);
    coupling::<Cp89>(Cp89::NP + Cp89::NXI + Cp89::NXJ);
}
