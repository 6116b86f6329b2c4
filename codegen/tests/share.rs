//! `Graph::share`: the consumer reading the producer's cached calls computes exactly what it
//! computed before, and caches only the calls both compute and it still reads.

use denmpc_codegen::{Function, Graph, pretty};

/// f = (sin(x0) x1, exp(cos(x0)) + sqrt(x1)), the consumer is the gradient of
/// lambda^T f plus a term with a call the producer does not make (tanh x1).
fn model() -> (Graph, Function, Function) {
    let mut g = Graph::new();
    let xv = g.vector("x", 2);
    let lv = g.vector("lambda", 2);
    let [x0, x1] = [g.var(xv, 0), g.var(xv, 1)];
    let [l0, l1] = [g.var(lv, 0), g.var(lv, 1)];
    let s = g.sin(x0);
    let f0 = g.mul(s, x1);
    let c = g.cos(x0);
    let e = g.exp(c);
    let r = g.sqrt(x1);
    let f1 = g.add(e, r);
    let producer = Function::new("f", &[xv]).output("out", vec![f0, f1]);
    let a = g.mul(l0, f0);
    let b = g.mul(l1, f1);
    let th = g.tanh(x1);
    let h = g.sum(&[a, b, th]);
    let grad = g.gradient(h, &[x0, x1]);
    let consumer = Function::new("h_x", &[xv, lv]).accumulate("out", grad);
    (g, producer, consumer)
}

#[test]
fn cached_consumer_is_bit_identical() {
    let (mut g, producer, consumer) = model();
    let shared = g
        .share(&producer, &consumer, "cache")
        .expect("shares calls");
    let xv = g.find_vector("x").unwrap();
    let lv = g.find_vector("lambda").unwrap();
    let cv = g.find_vector("cache").unwrap();
    for (x, lambda) in [([0.3, 1.7], [0.5, -2.0]), ([-2.1, 0.01], [3.0, 0.25])] {
        let inputs = [(xv, &x[..]), (lv, &lambda[..])];
        let stored = &shared.producer.outputs.last().unwrap().values;
        assert_eq!(shared.producer.outputs.last().unwrap().name, "cache");
        let cache = g.eval(stored, &inputs);
        let before = g.eval(&consumer.outputs[0].values, &inputs);
        let after = g.eval(
            &shared.consumer.outputs[0].values,
            &[(xv, &x[..]), (lv, &lambda[..]), (cv, &cache[..])],
        );
        assert_eq!(
            before.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            after.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
    }
}

#[test]
fn caches_only_shared_calls_the_consumer_reads() {
    let (mut g, producer, consumer) = model();
    let shared = g
        .share(&producer, &consumer, "cache")
        .expect("shares calls");
    let mut s = shared.consumer.clone();
    s.name = "h_x_cached".into();
    let code = pretty(g.emit_function(&s).unwrap());
    // sin, cos, exp and sqrt come from the cache; tanh (not in the producer) is still called.
    for call in [".sin()", ".cos()", ".exp()", ".sqrt()"] {
        assert!(!code.contains(call), "{call} recomputed:\n{code}");
    }
    assert!(code.contains(".tanh()"), "{code}");
    // d/dx0 reads sin, cos and exp; d/dx1 sqrt: four values, in id order.
    assert_eq!(shared.len, 4);
    let store = pretty(g.emit_function(&shared.producer).unwrap());
    assert!(store.contains("cache[3] ="), "{store}");
}

#[test]
fn nothing_shared_gives_none() {
    let mut g = Graph::new();
    let xv = g.vector("x", 1);
    let x = g.var(xv, 0);
    let s = g.sin(x);
    let two = g.constant(2.0);
    let lin = g.mul(two, x);
    let producer = Function::new("f", &[xv]).output("out", vec![s]);
    let consumer = Function::new("g", &[xv]).output("out", vec![lin]);
    assert!(g.share(&producer, &consumer, "cache").is_none());
    assert!(g.find_vector("cache").is_none());
}
