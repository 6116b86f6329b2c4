//! The per-component code of the composed functions, emitted once for both compositions: the
//! bound kernels of a generated component (`expand`: offsets read from a
//! `denmpc::component::Binding` at run time) and the per-entry code of an `ocp!` fixed
//! composition (`fixed`: offsets are constants of the composition). The sequence (parameters,
//! inputs, residuals, inequality handling, the fused stage kernel, scattering the gradients) is
//! written here once; the callers only say how the component and its sizes are named
//! ([`Site`]), where its entries are ([`Offsets`]) and what the buffers are called
//! ([`Buffers`]).
//!
//! Every emitted sequence is a list of statements for a closure or function returning
//! `Option<()>` (a buffer that does not fit gives `None`), with `arr` and `arr_mut` of
//! `denmpc::fixed` in scope.

use proc_macro2::{Literal, TokenStream};
use quote::{format_ident, quote};

/// A size of the component: a literal known at expansion time, or a constant path.
#[derive(Clone)]
pub(crate) enum Size {
    Lit(usize),
    Path(TokenStream),
}

impl Size {
    /// As a const generic argument (`3`, `{ T::NX }`).
    fn arg(&self) -> TokenStream {
        match self {
            Size::Lit(n) => {
                let l = Literal::usize_unsuffixed(*n);
                quote!(#l)
            }
            Size::Path(p) => quote!({ #p }),
        }
    }
    /// As an array length or value (`3`, `T::NX`).
    fn len(&self) -> TokenStream {
        match self {
            Size::Lit(n) => {
                let l = Literal::usize_unsuffixed(*n);
                quote!(#l)
            }
            Size::Path(p) => p.clone(),
        }
    }
}

/// Whether the component has constraint rows, if known at expansion time.
#[derive(Clone, Copy)]
pub(crate) enum Rows {
    /// Known: with rows, residuals and the inequality handling are emitted; without, neither.
    Known(bool),
    /// Decided in the emitted code by constant conditions on the sizes.
    Constant,
}

/// How the emitted code names one component.
pub(crate) struct Site {
    /// The path its kernels and `INFO` are reached through (`Name`, `<Ty as FixedAgent>`).
    pub path: TokenStream,
    pub agent: bool,
    /// `(nx, nu)` of every side.
    pub sides: Vec<(Size, Size)>,
    pub np: Size,
    pub neq: Size,
    pub nin: Size,
    /// Number of auxiliary variables of its inequality blocks.
    pub naux: TokenStream,
    pub rows: Rows,
}

/// Where a component's entries are: the offset expressions of the composition.
pub(crate) trait Offsets {
    /// First parameter in the parameter buffer.
    fn params(&self) -> TokenStream;
    /// First state of an agent in `x` (and in `dH/dx`, `lambda`, `dx`).
    fn own_states(&self) -> TokenStream;
    /// First control of an agent in `w` (and in the residual).
    fn own_controls(&self) -> TokenStream;
    /// First equality multiplier in `w` and first `ceq` row of the residual.
    fn equalities(&self) -> TokenStream;
    /// First auxiliary variable in `w` and in the residual.
    fn aux(&self) -> TokenStream;
    /// An expression of type `[f64; n]` (it may end in `?`): side `k`'s states gathered from
    /// `src` (constraints and couplings).
    fn gather_states(&self, k: usize, n: &TokenStream, src: &TokenStream) -> TokenStream;
    /// Side `k`'s controls gathered from `src`.
    fn gather_controls(&self, k: usize, n: &TokenStream, src: &TokenStream) -> TokenStream;
    /// Statement adding `g` into side `k`'s states of `dst`.
    fn scatter_states(&self, k: usize, g: &TokenStream, dst: &TokenStream) -> TokenStream;
    /// Statement adding `g` into side `k`'s controls of `dst`.
    fn scatter_controls(&self, k: usize, g: &TokenStream, dst: &TokenStream) -> TokenStream;
}

/// The names of the inputs in the emitted code.
pub(crate) struct Buffers {
    pub t: TokenStream,
    pub x: TokenStream,
    pub w: TokenStream,
    pub params: TokenStream,
}

/// The names of the further arguments and outputs of a stage.
pub(crate) struct StageBuffers {
    pub aux_target: TokenStream,
    pub lambda_next: TokenStream,
    pub dhdx: TokenStream,
    pub residual: TokenStream,
}

/// The parameters `p`, and per side `x{k}` (and `u{k}` with `controls`) as `&[f64; n]`; returns
/// the kernel arguments.
fn inputs(
    s: &Site,
    o: &dyn Offsets,
    params: &TokenStream,
    x: &TokenStream,
    w: &TokenStream,
    controls: bool,
) -> (TokenStream, Vec<TokenStream>) {
    let np = s.np.arg();
    let p_off = o.params();
    let mut code = quote!(let p = arr::<#np>(#params, #p_off)?;);
    let mut args = Vec::new();
    for (k, (nx, nu)) in s.sides.iter().enumerate() {
        let (xv, uv) = (format_ident!("x{}", k), format_ident!("u{}", k));
        let (nx, nu) = (nx.arg(), nu.arg());
        if s.agent {
            let (ox, ou) = (o.own_states(), o.own_controls());
            code.extend(quote!(let #xv = arr::<#nx>(#x, #ox)?;));
            if controls {
                code.extend(quote!(let #uv = arr::<#nu>(#w, #ou)?;));
            }
        } else {
            let gx = o.gather_states(k, &nx, x);
            code.extend(quote!(let #xv = &#gx;));
            if controls {
                let gu = o.gather_controls(k, &nu, w);
                code.extend(quote!(let #uv = &#gu;));
            }
        }
        args.push(quote!(#xv));
        if controls {
            args.push(quote!(#uv));
        }
    }
    (code, args)
}

/// The inputs and residuals of a stage: `p`, the sides' `x{k}`, `u{k}`, `ceq` and `cin`; returns
/// the kernel arguments. Used by `init_aux` of a fixed composition.
pub(crate) fn residual_inputs(
    s: &Site,
    o: &dyn Offsets,
    b: &Buffers,
) -> (TokenStream, Vec<TokenStream>) {
    let (mut code, args) = inputs(s, o, &b.params, &b.x, &b.w, true);
    let (path, t, neq, nin) = (&s.path, &b.t, s.neq.len(), s.nin.len());
    code.extend(quote! {
        let mut ceq = [0.0; #neq];
        let mut cin = [0.0; #nin];
        #path::residuals(#t, #(#args,)* p, &mut ceq, &mut cin);
    });
    (code, args)
}

/// The values an agent's dynamics left for its stage kernel: the buffer's name in the emitted
/// code and the number of values (`STAGE_CACHE` of the component).
pub(crate) struct Cache {
    pub buffer: TokenStream,
    pub len: usize,
}

impl Cache {
    /// The kernel argument, with its trailing comma.
    fn arg(&self, mutable: bool) -> TokenStream {
        let (buffer, len) = (&self.buffer, Literal::usize_unsuffixed(self.len));
        if mutable {
            quote!(arr_mut::<#len>(#buffer, 0)?,)
        } else {
            quote!(arr::<#len>(#buffer, 0)?,)
        }
    }
}

/// One stage of one component: its residual rows, the handling of its inequality rows, and its
/// share of `dH/dx` (into `dhdx`) and `dH/du` (into the residual's control rows). With `cache`
/// (agents only) the stage kernel reads the values the dynamics at the same point stored.
pub(crate) fn stage(
    s: &Site,
    o: &dyn Offsets,
    b: &Buffers,
    sb: &StageBuffers,
    cache: Option<&Cache>,
) -> TokenStream {
    let path = &s.path;
    let (neq_arg, neq, nin) = (s.neq.arg(), s.neq.len(), s.nin.len());
    let (t, w, residual, aux_target) = (&b.t, &b.w, &sb.residual, &sb.aux_target);
    let (eq, aux_off, naux) = (o.equalities(), o.aux(), &s.naux);
    let inequalities = quote! {
        let aux = #aux_off;
        ::denmpc::fixed::inequalities(
            &#path::INFO, p, &cin,
            #w.get(aux..aux + #naux)?,
            ::denmpc::fixed::window(#aux_target, aux..aux + #naux)?,
            &mut weight,
            #residual.get_mut(aux..aux + #naux)?,
        );
    };
    let (mut code, args) = inputs(s, o, &b.params, &b.x, w, true);
    let constraints = |code: TokenStream| {
        quote! {
            let mut ceq = [0.0; #neq];
            let mut cin = [0.0; #nin];
            let mut weight = [0.0; #nin];
            #path::residuals(#t, #(#args,)* p, &mut ceq, &mut cin);
            arr_mut::<#neq_arg>(#residual, #eq)?.copy_from_slice(&ceq);
            #code
        }
    };
    code.extend(match s.rows {
        // The blocks' methods are constants of the component: inlined and unrolled, with their
        // parameters read from `p`.
        Rows::Known(true) => constraints(inequalities),
        Rows::Known(false) => quote!(let weight = [0.0; 0];),
        // Constant condition: components without inequality rows skip the call.
        Rows::Constant => constraints(quote!(if #nin > 0 { #inequalities })),
    });
    let (dhdx, lambda_next) = (&sb.dhdx, &sb.lambda_next);
    if s.agent {
        let (nx, nu) = (s.sides[0].0.arg(), s.sides[0].1.arg());
        let (ox, ou) = (o.own_states(), o.own_controls());
        let (kernel, cached) = match cache {
            Some(c) => (quote!(stage_gradient_cached), Some(c.arg(false))),
            None => (quote!(stage_gradient), None),
        };
        code.extend(quote! {
            #path::#kernel(
                #t, #(#args,)* p,
                arr::<#nx>(#lambda_next, #ox)?,
                arr::<#neq_arg>(#w, #eq)?,
                &weight,
                #cached
                arr_mut::<#nx>(#dhdx, #ox)?,
                arr_mut::<#nu>(#residual, #ou)?,
            );
        });
    } else {
        let (mut locals, mut outs, mut scatters) =
            (TokenStream::new(), Vec::new(), TokenStream::new());
        for (k, (nx, nu)) in s.sides.iter().enumerate() {
            let (gx, gu) = (format_ident!("gx{}", k), format_ident!("gu{}", k));
            let (nx, nu) = (nx.len(), nu.len());
            locals.extend(quote!(let mut #gx = [0.0; #nx]; let mut #gu = [0.0; #nu];));
            outs.push(quote!(&mut #gx));
            outs.push(quote!(&mut #gu));
            scatters.extend(o.scatter_states(k, &quote!(&#gx), dhdx));
            scatters.extend(o.scatter_controls(k, &quote!(&#gu), residual));
        }
        code.extend(quote! {
            #locals
            #path::stage_gradient(
                #t, #(#args,)* p,
                arr::<#neq_arg>(#w, #eq)?,
                &weight,
                #(#outs),*
            );
            #scatters
        });
    }
    code
}

/// An agent's dynamics into `dx`; with `cache`, also the values its stage kernel reuses.
pub(crate) fn dynamics(
    s: &Site,
    o: &dyn Offsets,
    b: &Buffers,
    dx: &TokenStream,
    cache: Option<&Cache>,
) -> TokenStream {
    let (path, t, x, w, params) = (&s.path, &b.t, &b.x, &b.w, &b.params);
    let (nx, nu, np) = (s.sides[0].0.arg(), s.sides[0].1.arg(), s.np.arg());
    let (ox, ou, op) = (o.own_states(), o.own_controls(), o.params());
    let (kernel, cached) = match cache {
        Some(c) => (quote!(dynamics_caching), Some(c.arg(true))),
        None => (quote!(dynamics), None),
    };
    quote! {
        #path::#kernel(
            #t,
            arr::<#nx>(#x, #ox)?,
            arr::<#nu>(#w, #ou)?,
            arr::<#np>(#params, #op)?,
            arr_mut::<#nx>(#dx, #ox)?,
            #cached
        );
    }
}

/// The component's terminal gradient, added into `lambda`.
pub(crate) fn final_gradient(
    s: &Site,
    o: &dyn Offsets,
    b: &Buffers,
    lambda: &TokenStream,
) -> TokenStream {
    let (path, t) = (&s.path, &b.t);
    let (mut code, args) = inputs(s, o, &b.params, &b.x, &b.w, false);
    if s.agent {
        let (nx, ox) = (s.sides[0].0.arg(), o.own_states());
        code.extend(quote! {
            #path::final_gradient(#t, #(#args,)* p, arr_mut::<#nx>(#lambda, #ox)?);
        });
    } else {
        let (mut locals, mut outs, mut scatters) =
            (TokenStream::new(), Vec::new(), TokenStream::new());
        for (k, (nx, _)) in s.sides.iter().enumerate() {
            let gx = format_ident!("gx{}", k);
            let nx = nx.len();
            locals.extend(quote!(let mut #gx = [0.0; #nx];));
            outs.push(quote!(&mut #gx));
            scatters.extend(o.scatter_states(k, &quote!(&#gx), lambda));
        }
        code.extend(quote! {
            #locals
            #path::final_gradient(#t, #(#args,)* p, #(#outs),*);
            #scatters
        });
    }
    code
}
