//! The kernel's `topology!` macro (re-exported as `kernel::topology!`): a deployment's
//! instances, connections, services and rate groups declared in one place, expanded to a
//! struct whose routing, command dispatch, parameter loading, schedule and dictionary are
//! generated, statically dispatched code.
//!
//! The whole wiring is checked at build time, each error pointing at the offending line and
//! naming the instance and the port: what the macro can see itself (duplicate or overlapping
//! base ids, an output port number connected twice, an instance in two rate groups, a
//! divisor that does not divide the base rate, a connection going backward in the schedule
//! without `feedback`) is a `compile_error!`; what needs the components' own declarations
//! (port numbers outside a port array, an input connected twice or not at all, the wrong
//! kind of arrow, a rate-group entry the component does not declare) is a `const`
//! evaluation spanned at the declaration. See `kernel::topology` for the grammar.

use proc_macro::TokenStream;
use proc_macro2::{Span, TokenStream as Tokens};
use quote::{format_ident, quote, quote_spanned};
use std::collections::BTreeMap;
use syn::parse::{Parse, ParseStream};
use syn::{
    Attribute, Generics, Ident, LitInt, Token, Type, Visibility, braced, bracketed, parenthesized,
};

/// Declares a deployment; see the `kernel::topology` module for the grammar and checks.
#[proc_macro]
pub fn topology(input: TokenStream) -> TokenStream {
    let t = syn::parse_macro_input!(input as Topology);
    match expand(&t) {
        Ok(ts) => ts.into(),
        Err(e) => e.to_compile_error().into(),
    }
}

struct Topology {
    attrs: Vec<Attribute>,
    vis: Visibility,
    name: Ident,
    generics: Generics,
    instances: Vec<Instance>,
    services: Vec<(Ident, Ident)>,
    period: LitInt,
    groups: Vec<Group>,
}

struct Instance {
    name: Ident,
    ty: Type,
    base: LitInt,
    conns: Vec<Conn>,
}

struct Conn {
    port: Ident,
    sp: LitInt,
    queued: bool,
    dst: Ident,
    handler: Ident,
    dp: LitInt,
    feedback: Option<Ident>,
    /// `latest` or `fifo(N)`: how a connection across rate groups is queued.
    cross: Option<(Ident, Option<LitInt>)>,
    span: Span,
}

struct Group {
    div: LitInt,
    members: Vec<Member>,
}

struct Member {
    inst: Ident,
    entry: Option<Ident>,
}

fn keyword(input: ParseStream, kw: &str) -> syn::Result<Ident> {
    let id: Ident = input.parse()?;
    if id != kw {
        return Err(syn::Error::new(
            id.span(),
            format!("topology: expected `{kw}`"),
        ));
    }
    Ok(id)
}

impl Parse for Topology {
    fn parse(input: ParseStream) -> syn::Result<Self> {
        let attrs = input.call(Attribute::parse_outer)?;
        let vis: Visibility = input.parse()?;
        input.parse::<Token![struct]>()?;
        let name: Ident = input.parse()?;
        let mut generics: Generics = input.parse()?;
        generics.where_clause = input.parse()?;
        let body;
        braced!(body in input);

        keyword(&body, "instances")?;
        let inst_body;
        braced!(inst_body in body);
        let mut instances = Vec::new();
        while !inst_body.is_empty() {
            let name: Ident = inst_body.parse()?;
            inst_body.parse::<Token![:]>()?;
            let ty: Type = inst_body.parse()?;
            inst_body.parse::<Token![=]>()?;
            let base: LitInt = inst_body.parse()?;
            let cb;
            braced!(cb in inst_body);
            let mut conns = Vec::new();
            while !cb.is_empty() {
                let port: Ident = cb.parse()?;
                let sp_c;
                bracketed!(sp_c in cb);
                let sp: LitInt = sp_c.parse()?;
                let queued = if cb.peek(Token![->]) {
                    cb.parse::<Token![->]>()?;
                    false
                } else {
                    cb.parse::<Token![=>]>()?;
                    true
                };
                let dst: Ident = cb.parse()?;
                cb.parse::<Token![.]>()?;
                let handler: Ident = cb.parse()?;
                let dp_c;
                bracketed!(dp_c in cb);
                let dp: LitInt = dp_c.parse()?;
                let (mut feedback, mut cross) = (None, None);
                if cb.peek(Ident) {
                    let kw: Ident = cb.parse()?;
                    match kw.to_string().as_str() {
                        "feedback" => feedback = Some(kw),
                        "latest" => cross = Some((kw, None)),
                        "fifo" => {
                            let n;
                            parenthesized!(n in cb);
                            let depth: LitInt = n.parse()?;
                            cross = Some((kw, Some(depth)));
                        }
                        _ => {
                            return Err(syn::Error::new(
                                kw.span(),
                                "topology: expected `feedback`, `latest` or `fifo(N)`",
                            ));
                        }
                    }
                }
                let span = port.span().join(dp.span()).unwrap_or_else(|| port.span());
                conns.push(Conn {
                    port,
                    sp,
                    queued,
                    dst,
                    handler,
                    dp,
                    feedback,
                    cross,
                    span,
                });
                if cb.is_empty() {
                    break;
                }
                cb.parse::<Token![,]>()?;
            }
            instances.push(Instance {
                name,
                ty,
                base,
                conns,
            });
            if inst_body.is_empty() {
                break;
            }
            inst_body.parse::<Token![,]>()?;
        }

        keyword(&body, "services")?;
        let sb;
        braced!(sb in body);
        let mut services = Vec::new();
        while !sb.is_empty() {
            let k: Ident = sb.parse()?;
            sb.parse::<Token![:]>()?;
            let v: Ident = sb.parse()?;
            services.push((k, v));
            if sb.is_empty() {
                break;
            }
            sb.parse::<Token![,]>()?;
        }

        keyword(&body, "rate_groups")?;
        let pb;
        parenthesized!(pb in body);
        keyword(&pb, "base_period_us")?;
        pb.parse::<Token![=]>()?;
        let period: LitInt = pb.parse()?;
        let gb;
        braced!(gb in body);
        let mut groups = Vec::new();
        while !gb.is_empty() {
            let div: LitInt = gb.parse()?;
            gb.parse::<Token![:]>()?;
            let mb;
            bracketed!(mb in gb);
            let mut members = Vec::new();
            while !mb.is_empty() {
                let inst: Ident = mb.parse()?;
                let entry = if mb.peek(Token![.]) {
                    mb.parse::<Token![.]>()?;
                    Some(mb.parse::<Ident>()?)
                } else {
                    None
                };
                members.push(Member { inst, entry });
                if mb.is_empty() {
                    break;
                }
                mb.parse::<Token![,]>()?;
            }
            groups.push(Group { div, members });
            if gb.is_empty() {
                break;
            }
            gb.parse::<Token![,]>()?;
        }
        Ok(Self {
            attrs,
            vis,
            name,
            generics,
            instances,
            services,
            period,
            groups,
        })
    }
}

/// The instance span of the kernel's ids (`kernel::defs::INSTANCE_SPAN`).
const INSTANCE_SPAN: u64 = 0x1000;

fn err(span: Span, msg: impl std::fmt::Display) -> syn::Error {
    syn::Error::new(span, format!("topology: {msg}"))
}

/// Collects every error instead of stopping at the first.
#[derive(Default)]
struct Errors(Option<syn::Error>);

impl Errors {
    fn push(&mut self, e: syn::Error) {
        match &mut self.0 {
            Some(all) => all.combine(e),
            None => self.0 = Some(e),
        }
    }
}

fn expand(t: &Topology) -> syn::Result<Tokens> {
    let mut errors = Errors::default();
    let kernel = quote!(::kernel);

    // Instances by name.
    let mut index: BTreeMap<String, usize> = BTreeMap::new();
    for (i, inst) in t.instances.iter().enumerate() {
        if index.insert(inst.name.to_string(), i).is_some() {
            errors.push(err(
                inst.name.span(),
                format!("instance `{}` is declared twice", inst.name),
            ));
        }
    }

    // Base ids: multiples of the span, no two alike.
    let mut bases: Vec<(u64, &Ident)> = Vec::new();
    for inst in &t.instances {
        let b: u64 = inst.base.base10_parse()?;
        if b % INSTANCE_SPAN != 0 {
            errors.push(err(
                inst.base.span(),
                format!(
                    "`{}`'s base id {b:#x} is not a multiple of {INSTANCE_SPAN:#x}",
                    inst.name
                ),
            ));
        }
        if let Some((_, other)) = bases
            .iter()
            .find(|(x, _)| *x / INSTANCE_SPAN == b / INSTANCE_SPAN)
        {
            errors.push(err(
                inst.base.span(),
                format!(
                    "`{}`'s base id {b:#x} overlaps `{other}`'s ids (each instance owns {INSTANCE_SPAN:#x} ids)",
                    inst.name
                ),
            ));
        }
        bases.push((b, &inst.name));
    }

    // Services.
    let mut service = |key: &str| -> Option<Ident> {
        let found = t
            .services
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.clone());
        if found.is_none() {
            errors.push(err(t.name.span(), format!("services: `{key}` is missing")));
        }
        found
    };
    let disp = service("dispatcher");
    let evlog = service("event_log");
    let tlmchan = service("telemetry");
    let prmdb = service("params");
    let rg = service("rate_groups");
    for (k, v) in &t.services {
        let known = [
            "dispatcher",
            "event_log",
            "telemetry",
            "params",
            "rate_groups",
        ];
        if !known.contains(&k.to_string().as_str()) {
            errors.push(err(k.span(), format!("services: unknown service `{k}`")));
        }
        if !index.contains_key(&v.to_string()) {
            errors.push(err(v.span(), format!("services: no instance `{v}`")));
        }
    }

    // Rate groups: divisors, membership, positions in the schedule.
    let period: u64 = t.period.base10_parse()?;
    if period == 0 || 1_000_000 % period != 0 {
        errors.push(err(
            t.period.span(),
            format!("base period {period} us is not a whole fraction of a second"),
        ));
    }
    let base_rate = 1_000_000u64.checked_div(period).unwrap_or(0);
    let mut group_of: BTreeMap<String, usize> = BTreeMap::new();
    let mut positions: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    let mut entries: BTreeMap<String, Vec<String>> = BTreeMap::new();
    let mut pos = 0usize;
    let mut prev_div: Option<u64> = None;
    for (g, group) in t.groups.iter().enumerate() {
        let d: u64 = group.div.base10_parse()?;
        if d == 0 || base_rate % d != 0 {
            errors.push(err(
                group.div.span(),
                format!("rate-group divisor {d} does not divide the base rate of {base_rate} Hz"),
            ));
        }
        if let Some(p) = prev_div {
            if d <= p || (p != 0 && d % p != 0) {
                errors.push(err(
                    group.div.span(),
                    format!("rate-group divisor {d} is not a multiple of the faster group's {p} (groups go fastest first, harmonic)"),
                ));
            }
        }
        prev_div = Some(d);
        for m in &group.members {
            let name = m.inst.to_string();
            if !index.contains_key(&name) {
                errors.push(err(
                    m.inst.span(),
                    format!("rate group {d}: no instance `{name}`"),
                ));
                continue;
            }
            if let Some(&other) = group_of.get(&name) {
                if other != g {
                    errors.push(err(
                        m.inst.span(),
                        format!("`{name}` is in two rate groups"),
                    ));
                }
            }
            group_of.insert(name.clone(), g);
            let entry = m
                .entry
                .as_ref()
                .map_or_else(|| "schedule".to_string(), ToString::to_string);
            let list = entries.entry(name.clone()).or_default();
            if list.contains(&entry) {
                errors.push(err(
                    m.inst.span(),
                    format!("`{name}.{entry}` is scheduled twice"),
                ));
            }
            list.push(entry);
            positions.entry(name).or_default().push(pos);
            pos += 1;
        }
    }

    // Instances outside every rate group (no entry points: a passive component that is
    // only called, or a service) run in the group of the instances that call them through
    // sync connections; with none, in the dispatcher's group.
    let n_inst = t.instances.len();
    let mut gi: Vec<Option<usize>> = t
        .instances
        .iter()
        .map(|i| group_of.get(&i.name.to_string()).copied())
        .collect();
    for _ in 0..n_inst {
        for (i, inst) in t.instances.iter().enumerate() {
            let Some(g) = gi[i] else { continue };
            for c in &inst.conns {
                if c.queued || c.cross.is_some() || c.feedback.is_some() {
                    continue;
                }
                if let Some(&d) = index.get(&c.dst.to_string()) {
                    if gi[d].is_none() {
                        gi[d] = Some(g);
                    }
                }
            }
        }
    }
    let disp_group = disp
        .as_ref()
        .and_then(|d| gi.get(*index.get(&d.to_string())?).copied().flatten())
        .unwrap_or(0);
    let gi: Vec<usize> = gi.into_iter().map(|g| g.unwrap_or(disp_group)).collect();
    let group_label = |g: usize| -> String {
        t.groups
            .get(g)
            .map_or_else(String::new, |gr| format!("rate group {}", gr.div))
    };

    // Connections: syntactic checks.
    let mut out_used: BTreeMap<(String, String, String, String), Span> = BTreeMap::new();
    for (si, inst) in t.instances.iter().enumerate() {
        for c in &inst.conns {
            let dst = c.dst.to_string();
            let Some(&di) = index.get(&dst) else {
                errors.push(err(c.dst.span(), format!("no instance `{dst}`")));
                continue;
            };
            let crosses = gi[si] != gi[di];
            let arrow = if c.queued { "=>" } else { "->" };
            let what = format!(
                "`{}.{}[{}] {arrow} {dst}.{}[{}]`",
                inst.name, c.port, c.sp, c.handler, c.dp
            );
            match (&c.cross, crosses) {
                (Some((kw, _)), false) => errors.push(err(
                    kw.span(),
                    format!("{what} stays in one rate group: `{kw}` is for connections between rate groups"),
                )),
                (Some((kw, None)), true) if c.queued => errors.push(err(
                    kw.span(),
                    format!("{what} is async, a FIFO: declare `fifo(N)`, not `latest`"),
                )),
                (Some((_, Some(n))), _) if n.base10_parse::<usize>().unwrap_or(0) == 0 => errors.push(err(
                    n.span(),
                    format!("{what}: a FIFO holds at least one message"),
                )),
                (None, true) if c.feedback.is_some() => errors.push(err(
                    c.span,
                    format!("{what} crosses rate groups (`{}` runs in {}, `{dst}` in {}): `feedback` is within a group; declare `latest` or `fifo(N)`", inst.name, group_label(gi[si]), group_label(gi[di])),
                )),
                (None, true) if !c.queued => errors.push(err(
                    c.span,
                    format!("{what} crosses rate groups (`{}` runs in {}, `{dst}` in {}): declare how it is queued, `latest` or `fifo(N)`", inst.name, group_label(gi[si]), group_label(gi[di])),
                )),
                _ => {}
            }
            // One output port number may feed several inputs (fan-out: the message is
            // stored once and handed to each by reference), but not the same one twice.
            let key = (
                inst.name.to_string(),
                c.port.to_string(),
                c.sp.to_string(),
                format!("{dst}.{}[{}]", c.handler, c.dp),
            );
            if out_used.insert(key, c.span).is_some() {
                errors.push(err(
                    c.span,
                    format!(
                        "`{}.{}[{}] -> {dst}.{}[{}]` is declared twice",
                        inst.name, c.port, c.sp, c.handler, c.dp
                    ),
                ));
            }
            if inst.name == dst && !c.queued && c.feedback.is_none() {
                errors.push(err(
                    c.span,
                    format!(
                        "`{}.{}[{}]`: a sync connection to its own instance would re-enter it; make it `feedback` or async",
                        inst.name, c.port, c.sp
                    ),
                ));
            }
            let src_pos = positions.get(&inst.name.to_string());
            let dst_pos = positions.get(&dst);
            let backward = match (src_pos, dst_pos) {
                _ if crosses => false,
                (Some(s), Some(d)) => {
                    let first_src = s.iter().min().copied().unwrap_or(0);
                    let last_dst = d.iter().max().copied().unwrap_or(0);
                    first_src >= last_dst
                }
                _ => false,
            };
            match (&c.feedback, c.queued, backward) {
                (Some(f), true, _) => errors.push(err(
                    f.span(),
                    format!("`{}.{}[{}] => {dst}.{}`: an async connection is already queued; `feedback` is for sync ones", inst.name, c.port, c.sp, c.handler),
                )),
                (Some(f), false, false) => errors.push(err(
                    f.span(),
                    format!("`{}.{}[{}] -> {dst}.{}` goes forward in the schedule: it is not a feedback connection", inst.name, c.port, c.sp, c.handler),
                )),
                (None, false, true) => errors.push(err(
                    c.span,
                    format!("`{}.{}[{}] -> {dst}.{}` goes backward in the schedule (`{dst}` runs before `{}`): reorder the rate groups or mark it `feedback` (delivered next cycle)", inst.name, c.port, c.sp, c.handler, inst.name),
                )),
                _ => {}
            }
        }
    }
    if let Some(e) = errors.0 {
        return Err(e);
    }
    let (Some(disp), Some(evlog), Some(tlmchan), Some(prmdb), Some(rg)) =
        (disp, evlog, tlmchan, prmdb, rg)
    else {
        return Err(err(t.name.span(), "services are incomplete"));
    };

    let name = &t.name;
    let name_str = name.to_string();
    let vis = &t.vis;
    let attrs = &t.attrs;
    let generics = &t.generics;
    let where_clause = &t.generics.where_clause;
    let (impl_g, ty_g, where_g) = t.generics.split_for_impl();
    let parts = format_ident!("{}Parts", name);
    let cross_ty = format_ident!("{}Cross", name);
    let hooks_ty = format_ident!("{}Hooks", name);
    let ty_of = |n: &Ident| -> &Type { &t.instances[index[&n.to_string()]].ty };

    let insts: Vec<&Ident> = t.instances.iter().map(|i| &i.name).collect();
    let tys: Vec<&Type> = t.instances.iter().map(|i| &i.ty).collect();
    let bases: Vec<&LitInt> = t.instances.iter().map(|i| &i.base).collect();
    let inst_docs: Vec<String> = insts
        .iter()
        .map(|i| format!("The `{i}` instance."))
        .collect();
    let ng = t.groups.len();
    let group_idx: Vec<usize> = gi.clone();
    let of = |n: &Ident| -> usize { gi[index[&n.to_string()]] };
    let (disp_g, evlog_g, tlm_g, prm_g, rg_g) =
        (of(&disp), of(&evlog), of(&tlmchan), of(&prmdb), of(&rg));
    let div_of: Vec<u64> = t
        .groups
        .iter()
        .map(|g| g.div.base10_parse::<u64>().unwrap_or(1))
        .collect();
    let group_ty = |g: usize| format_ident!("{}Group{}", name, g);
    let bus_field = |g: usize| -> Ident {
        if g == disp_g {
            format_ident!("bus")
        } else {
            format_ident!("__bus{}", g)
        }
    };
    // The view's generics: a lifetime first, then the deployment's.
    let mut view_generics = t.generics.clone();
    view_generics.params.insert(0, syn::parse_quote!('a));
    let (view_impl_g, view_ty_g, _) = view_generics.split_for_impl();
    let ty_args: Vec<Tokens> = t
        .generics
        .params
        .iter()
        .map(|p| match p {
            syn::GenericParam::Type(x) => {
                let i = &x.ident;
                quote!(#i)
            }
            syn::GenericParam::Lifetime(l) => {
                let l = &l.lifetime;
                quote!(#l)
            }
            syn::GenericParam::Const(c) => {
                let i = &c.ident;
                quote!(#i)
            }
        })
        .collect();
    let view_ty = |g: usize| -> Tokens {
        let v = group_ty(g);
        quote!(#v<'_, #(#ty_args),*>)
    };

    // Checks and descriptors.
    let mut checks = Vec::new();
    let mut conn_defs = Vec::new();
    let mut sources: BTreeMap<String, Vec<(String, String, Span)>> = BTreeMap::new();
    // Per group: feedback latches (field, type, init, delivery), route functions, the
    // drain of what crosses into it.
    let mut fb_fields = Vec::new(); // (group, field, type)
    let mut fb_deliver: Vec<Vec<Tokens>> = vec![Vec::new(); ng];
    let mut route_fns: Vec<Vec<Tokens>> = vec![Vec::new(); ng];
    let mut routes: Vec<Vec<Tokens>> = vec![Vec::new(); ng];
    let mut drains: Vec<Vec<Tokens>> = vec![Vec::new(); ng];
    let mut cross_fields = Vec::new();
    let mut cross_inits = Vec::new();
    let mut cross_lens = Vec::new();

    let mut fb_n = 0usize;
    let mut x_n = 0usize;
    for (si, inst) in t.instances.iter().enumerate() {
        let src = &inst.name;
        let src_ty = &inst.ty;
        let sg = gi[si];
        let mut arms = Vec::new();
        for c in &inst.conns {
            let dst = &c.dst;
            let dst_ty = ty_of(dst);
            let dg = of(dst);
            let port = &c.port;
            let handler = &c.handler;
            let sp = &c.sp;
            let dp = &c.dp;
            let queued = c.queued;
            let feedback = c.feedback.is_some();
            let crosses = sg != dg;
            let (src_s, port_s, dst_s, handler_s) = (
                src.to_string(),
                port.to_string(),
                dst.to_string(),
                handler.to_string(),
            );
            let cross_s = match (&c.cross, crosses, queued) {
                (Some((kw, None)), _, _) => kw.to_string(),
                (Some((_, Some(n))), _, _) => format!("fifo({})", n.base10_digits()),
                (None, true, true) => "fifo(16)".to_string(),
                _ => String::new(),
            };
            let mark = if disp == dst_s {
                quote!(*self.pending = true;)
            } else {
                quote!()
            };
            let conn_s = format!(
                "{src_s}.{port_s}[{}] {} {dst_s}.{handler_s}[{}]",
                sp.base10_digits(),
                if queued { "=>" } else { "->" },
                dp.base10_digits()
            );
            sources.entry(dst_s.clone()).or_default().push((
                handler_s.clone(),
                dp.base10_digits().to_string(),
                c.span,
            ));
            checks.push(quote_spanned! {c.span=>
                ::kernel::topology::check_connection(
                    <#src_ty as ::kernel::ports::Ports>::OUTPUTS,
                    <#dst_ty as ::kernel::ports::Ports>::INPUTS,
                    #conn_s, #port_s, #sp, #handler_s, #dp, #queued,
                );
            });
            conn_defs.push(quote! {
                #kernel::ports::ConnectionDef {
                    from: #kernel::ports::PortRef { instance: #src_s, port: #port_s, index: #sp },
                    to: #kernel::ports::PortRef { instance: #dst_s, port: #handler_s, index: #dp },
                    queued: #queued,
                    feedback: #feedback,
                    cross: #cross_s,
                }
            });
            let after_dst = format_ident!("route_after_{}", dst);
            if crosses {
                // A channel in the shared record: written here, drained at the start of
                // the receiving group's cycle.
                let field = format_ident!("c{}", x_n);
                x_n += 1;
                let latest = matches!(&c.cross, Some((_, None)));
                if latest {
                    cross_fields.push(quote! {
                        #field: #kernel::cross::Latest<<#src_ty as #kernel::Component>::Out>,
                    });
                    cross_inits.push(quote! { #field: #kernel::cross::Latest::new(), });
                    arms.push(quote_spanned! {c.span=>
                        if let ::core::option::Option::Some((n, _)) = msg.#port() {
                            if n == #sp {
                                delivered = true;
                                self.x.#field.write(::core::clone::Clone::clone(msg));
                            }
                        }
                    });
                    drains[dg].push(quote_spanned! {c.span=>
                        if let ::core::option::Option::Some(msg) = self.x.#field.take() {
                            got = true;
                            if let ::core::option::Option::Some((_, v)) = msg.#port() {
                                let (c, mut ctx) = self.#dst.split(&mut *self.bus);
                                c.#handler(&mut ctx, #dp, v);
                            }
                            self.#after_dst();
                        }
                    });
                } else {
                    let depth: Tokens = match &c.cross {
                        Some((_, Some(n))) => quote!(#n),
                        _ => quote!(#kernel::cross::ASYNC_DEPTH),
                    };
                    cross_fields.push(quote! {
                        #field: #kernel::cross::Fifo<<#src_ty as #kernel::Component>::Out, { #depth }>,
                    });
                    cross_inits.push(quote! { #field: #kernel::cross::Fifo::new(), });
                    arms.push(quote_spanned! {c.span=>
                        if let ::core::option::Option::Some((n, _)) = msg.#port() {
                            if n == #sp {
                                delivered = true;
                                if !self.x.#field.push(::core::clone::Clone::clone(msg)) {
                                    self.bus.drops.async_queue = self.bus.drops.async_queue.saturating_add(1);
                                }
                            }
                        }
                    });
                    let deliver = if queued {
                        let dmark = if disp == dst_s {
                            quote!(*self.pending = true;)
                        } else {
                            quote!()
                        };
                        quote_spanned! {c.span=>
                            #dmark
                            if !self.#dst.comp.#handler.push((#dp, ::core::clone::Clone::clone(v))) {
                                self.bus.drops.async_queue = self.bus.drops.async_queue.saturating_add(1);
                            }
                        }
                    } else {
                        quote_spanned! {c.span=>
                            let (c, mut ctx) = self.#dst.split(&mut *self.bus);
                            c.#handler(&mut ctx, #dp, v);
                        }
                    };
                    drains[dg].push(quote_spanned! {c.span=>
                        for _ in 0..#depth {
                            let ::core::option::Option::Some(msg) = self.x.#field.pop() else { break };
                            got = true;
                            if let ::core::option::Option::Some((_, v)) = msg.#port() {
                                #deliver
                            }
                            // Each message's consequences routed before the next (an
                            // outbox holds a few messages, a channel many).
                            self.#after_dst();
                        }
                    });
                }
                cross_lens.push(quote! { + self.__x.#field.len() });
            } else if feedback {
                let field = format_ident!("__feedback{}", fb_n);
                fb_n += 1;
                fb_fields.push((
                    sg,
                    field.clone(),
                    quote!(#kernel::Queue<<#src_ty as #kernel::Component>::Out, { #kernel::topology::FEEDBACK_DEPTH }>),
                ));
                arms.push(quote_spanned! {c.span=>
                    if let ::core::option::Option::Some((n, _)) = msg.#port() {
                        if n == #sp {
                            delivered = true;
                            self.bus.touch();
                            if !self.#field.push(::core::clone::Clone::clone(msg)) {
                                self.bus.drops.async_queue = self.bus.drops.async_queue.saturating_add(1);
                            }
                        }
                    }
                });
                fb_deliver[sg].push(quote_spanned! {c.span=>
                    {
                        let mut delivered = false;
                        for _ in 0..#kernel::topology::FEEDBACK_DEPTH {
                            let ::core::option::Option::Some(msg) = self.#field.pop() else { break };
                            delivered = true;
                            if let ::core::option::Option::Some((_, v)) = msg.#port() {
                                let (c, mut ctx) = self.#dst.split(&mut *self.bus);
                                c.#handler(&mut ctx, #dp, v);
                            }
                        }
                        // Route what the handler sent (nothing on a cycle without feedback).
                        if delivered {
                            self.#after_dst();
                        }
                    }
                });
            } else if queued {
                arms.push(quote_spanned! {c.span=>
                    if let ::core::option::Option::Some((n, v)) = msg.#port() {
                        if n == #sp {
                            delivered = true;
                            self.bus.touch();
                            #mark
                            if !self.#dst.comp.#handler.push((#dp, ::core::clone::Clone::clone(v))) {
                                self.bus.drops.async_queue = self.bus.drops.async_queue.saturating_add(1);
                            }
                        }
                    }
                });
            } else {
                arms.push(quote_spanned! {c.span=>
                    if let ::core::option::Option::Some((n, v)) = msg.#port() {
                        if n == #sp {
                            delivered = true;
                            #mark
                            let (c, mut ctx) = self.#dst.split(&mut *self.bus);
                            c.#handler(&mut ctx, #dp, v);
                        }
                    }
                });
            }
        }
        let route_fn = format_ident!("__route_{}", src);
        routes[sg].push(quote! { moved |= self.#route_fn(); });
        route_fns[sg].push(quote! {
            /// Delivers what this instance sent (read in place, then cleared).
            #[inline(always)]
            #[allow(unused_variables)]
            fn #route_fn(&mut self) -> bool {
                if self.#src.out.is_empty() {
                    return false;
                }
                for msg in self.#src.out.as_slice() {
                    #[allow(unused_mut)]
                    let mut delivered = false;
                    #(#arms)*
                    if !delivered {
                        self.bus.drops.unconnected = self.bus.drops.unconnected.saturating_add(1);
                    }
                }
                self.#src.out.clear();
                true
            }
        });
    }

    // Routing after a member: the member's outbox, then those of the instances its sync
    // connections reach within its group, in a topological order of the sync graph (each
    // routed once, after everything that feeds it); then the services if the bus holds
    // anything for them. A service member, or a member whose reach has a cycle, routes its
    // whole group instead.
    let mut succ: Vec<Vec<usize>> = vec![Vec::new(); n_inst];
    for (i, inst) in t.instances.iter().enumerate() {
        for c in &inst.conns {
            let d = index[&c.dst.to_string()];
            if !c.queued && c.feedback.is_none() && gi[d] == gi[i] && !succ[i].contains(&d) {
                succ[i].push(d);
            }
        }
    }
    let mut indeg = vec![0usize; n_inst];
    for s in &succ {
        for &d in s {
            indeg[d] += 1;
        }
    }
    let mut topo_pos: Vec<Option<usize>> = vec![None; n_inst];
    let mut done = 0usize;
    while let Some(next) = (0..n_inst).find(|&i| topo_pos[i].is_none() && indeg[i] == 0) {
        topo_pos[next] = Some(done);
        done += 1;
        for &d in &succ[next] {
            indeg[d] -= 1;
        }
    }
    let service_names: Vec<String> = [&disp, &evlog, &tlmchan, &prmdb, &rg]
        .iter()
        .map(ToString::to_string)
        .collect();
    let mut after_fns: Vec<Vec<Tokens>> = vec![Vec::new(); ng];
    for (i, inst) in t.instances.iter().enumerate() {
        let mut reach: Vec<usize> = Vec::new();
        let mut stack = succ[i].clone();
        while let Some(d) = stack.pop() {
            if !reach.contains(&d) {
                reach.push(d);
                stack.extend(succ[d].iter().copied());
            }
        }
        let cyclic =
            topo_pos[i].is_none() || reach.iter().any(|&d| topo_pos[d].is_none() || d == i);
        let after_fn = format_ident!("route_after_{}", inst.name);
        let doc = format!(
            "Routes what `{}` sent, then what that made the instances downstream send, then \
             the services if anything waits for them: what the schedule does after `{}` runs.",
            inst.name, inst.name
        );
        let body = if service_names.contains(&inst.name.to_string()) {
            quote! { self.propagate(); }
        } else if cyclic {
            // A loop of sync connections (e.g. state to the controller, its target back to
            // the arm): route this instance and what it reaches until nothing moves
            // (bounded), then the services if anything waits for them.
            let order: Vec<usize> = std::iter::once(i)
                .chain(reach.iter().copied().filter(|&d| d != i))
                .collect();
            let fns: Vec<Ident> = order
                .iter()
                .map(|&d| format_ident!("__route_{}", t.instances[d].name))
                .collect();
            quote! {
                let mut passes = 0usize;
                loop {
                    let mut moved = false;
                    #( moved |= self.#fns(); )*
                    if !moved {
                        break;
                    }
                    passes += 1;
                    if passes == #kernel::topology::MAX_ROUTING_PASSES {
                        self.bus.drops.routing_bound = self.bus.drops.routing_bound.saturating_add(1);
                        break;
                    }
                }
                self.settle();
            }
        } else {
            reach.sort_by_key(|&d| topo_pos[d]);
            let fns: Vec<Ident> = std::iter::once(i)
                .chain(reach)
                .map(|d| format_ident!("__route_{}", t.instances[d].name))
                .collect();
            quote! {
                #( self.#fns(); )*
                self.settle();
            }
        };
        after_fns[gi[i]].push(quote! {
            #[doc = #doc]
            #[inline]
            pub fn #after_fn(&mut self) {
                #body
            }
        });
    }

    // Per-instance checks: every input port number has the sources it needs; the rate
    // groups run exactly the entry points the component declares.
    for inst in &t.instances {
        let n = inst.name.to_string();
        let ty = &inst.ty;
        let srcs = sources.get(&n).cloned().unwrap_or_default();
        let pairs: Vec<Tokens> = srcs
            .iter()
            .map(|(h, i, _)| {
                let i: usize = i.parse().unwrap_or(usize::MAX);
                quote!((#h, #i))
            })
            .collect();
        let sched: Vec<String> = entries.get(&n).cloned().unwrap_or_default();
        let span = inst.name.span();
        checks.push(quote_spanned! {span=>
            ::kernel::topology::check_sources(<#ty as ::kernel::ports::Ports>::INPUTS, #n, &[#(#pairs),*]);
            ::kernel::topology::check_schedule(<#ty as ::kernel::ports::Ports>::SCHED, #n, &[#(#sched),*]);
        });
    }

    // The shared record's per-group channels: commands into every group but the
    // dispatcher's; events, responses and parameter updates out of every group but the
    // event log's, the dispatcher's and the parameter database's; a telemetry snapshot of
    // every group but the telemetry service's.
    let gfield = |p: &str, g: usize| format_ident!("{}{}", p, g);
    let mut snap_inits = Vec::new();
    for g in 0..ng {
        if g != disp_g {
            let f = gfield("cmd", g);
            cross_fields.push(quote! { #f: #kernel::cross::Fifo<#kernel::packet::CommandPacket, { #kernel::cross::COMMAND_DEPTH }>, });
            cross_inits.push(quote! { #f: #kernel::cross::Fifo::new(), });
            cross_lens.push(quote! { + self.__x.#f.len() });
        }
        if g != evlog_g {
            let f = gfield("ev", g);
            cross_fields.push(quote! { #f: #kernel::cross::Fifo<#kernel::bus::EventRecord, { #kernel::cross::EVENT_DEPTH }>, });
            cross_inits.push(quote! { #f: #kernel::cross::Fifo::new(), });
            cross_lens.push(quote! { + self.__x.#f.len() });
        }
        if g != disp_g {
            let f = gfield("rsp", g);
            cross_fields.push(quote! { #f: #kernel::cross::Fifo<#kernel::bus::CmdResponse, { #kernel::cross::RESPONSE_DEPTH }>, });
            cross_inits.push(quote! { #f: #kernel::cross::Fifo::new(), });
            cross_lens.push(quote! { + self.__x.#f.len() });
        }
        if g != prm_g {
            let f = gfield("prm", g);
            cross_fields.push(quote! { #f: #kernel::cross::Fifo<#kernel::bus::ParamUpdate, { #kernel::cross::PARAM_DEPTH }>, });
            cross_inits.push(quote! { #f: #kernel::cross::Fifo::new(), });
            cross_lens.push(quote! { + self.__x.#f.len() });
        }
        if g != tlm_g {
            let f = gfield("tlm", g);
            let members: Vec<&Ident> = insts
                .iter()
                .zip(&gi)
                .filter(|(_, x)| **x == g)
                .map(|(i, _)| *i)
                .collect();
            cross_fields.push(quote! { #f: #kernel::cross::Snapshot, });
            cross_inits.push(quote! { #f: #kernel::cross::Snapshot::default(), });
            snap_inits.push(quote! { this.__x.#f = #kernel::cross::Snapshot::new(::core::iter::empty() #(.chain(this.#members.telemetry().iter()))*); });
        }
    }

    // The views: one per rate group, with its instances, its bus and the shared record.
    let mut view_defs = Vec::new();
    let mut view_builds = Vec::new();
    let mut group_defs = Vec::new();
    let mut divisors = Vec::new();
    let mut lockstep = Vec::new();
    let mut lockstep_traced = Vec::new();
    let mut propagate_all = Vec::new();
    for (g, group) in t.groups.iter().enumerate() {
        let div = &group.div;
        divisors.push(div.clone());
        let vt = group_ty(g);
        let own: Vec<usize> = (0..n_inst).filter(|&i| gi[i] == g).collect();
        let own_insts: Vec<&Ident> = own.iter().map(|&i| insts[i]).collect();
        let own_tys: Vec<&Type> = own.iter().map(|&i| tys[i]).collect();
        let own_bases: Vec<&LitInt> = own.iter().map(|&i| bases[i]).collect();
        let own_docs: Vec<String> = own.iter().map(|&i| inst_docs[i].clone()).collect();
        let own_fb: Vec<(&Ident, &Tokens)> = fb_fields
            .iter()
            .filter(|(fg, _, _)| *fg == g)
            .map(|(_, f, ty)| (f, ty))
            .collect();
        let fb_names: Vec<&Ident> = own_fb.iter().map(|(f, _)| *f).collect();
        let fb_tys: Vec<&Tokens> = own_fb.iter().map(|(_, t)| *t).collect();

        // Members.
        let mut members = Vec::new();
        let mut member_defs = Vec::new();
        for m in &group.members {
            let inst = &m.inst;
            let inst_s = inst.to_string();
            let label = match &m.entry {
                Some(e) => format!("{inst}.{e}"),
                None => inst_s.clone(),
            };
            let entry_s = m
                .entry
                .as_ref()
                .map_or_else(|| "schedule".to_string(), ToString::to_string);
            member_defs.push(quote! {
                #kernel::ports::MemberDef { instance: #inst_s, entry: #entry_s }
            });
            let call = match &m.entry {
                Some(e) => quote_spanned! {e.span()=> c.#e(&mut ctx); },
                None => quote! {
                    #kernel::Component::dispatch(c, &mut ctx);
                    #kernel::Component::schedule(c, &mut ctx);
                },
            };
            let after_fn = format_ident!("route_after_{}", inst);
            members.push(quote! {
                {
                    let (c, mut ctx) = self.#inst.split(&mut *self.bus);
                    #call
                }
                self.#after_fn();
                if TRACE {
                    after(self.undelivered(), #label);
                }
            });
        }
        group_defs.push(quote! {
            #kernel::ports::RateGroupDef { divisor: #div, members: &[#(#member_defs),*] }
        });

        // Commands run here for the instances of this group; the dispatcher's group hands
        // the others' to their group's channel (full: BUSY).
        let mut forward_cmd = Vec::new();
        if g == disp_g {
            for h in 0..ng {
                if h == g {
                    continue;
                }
                let f = gfield("cmd", h);
                for i in (0..n_inst).filter(|&i| gi[i] == h) {
                    let b = bases[i];
                    forward_cmd.push(quote! {
                        if cmd.opcode >= #b && cmd.opcode - #b < #kernel::defs::INSTANCE_SPAN {
                            if !self.x.#f.push(::core::clone::Clone::clone(cmd)) {
                                let _ = self.bus.responses.push(#kernel::bus::CmdResponse {
                                    opcode: cmd.opcode,
                                    seq: cmd.seq,
                                    status: #kernel::CmdStatus::Busy,
                                });
                                self.bus.touch();
                            }
                            return true;
                        }
                    });
                }
            }
        }
        let cmd_in = if g == disp_g {
            quote! {}
        } else {
            let f = gfield("cmd", g);
            quote! {
                for _ in 0..#kernel::cross::COMMAND_DEPTH {
                    let ::core::option::Option::Some(cmd) = self.x.#f.pop() else { break };
                    got = true;
                    let _ = self.run_command(&cmd);
                    self.propagate();
                }
            }
        };
        // What the services of this group receive from the other groups: each item handed
        // to its service and its consequences routed before the next.
        let mut svc_in = Vec::new();
        let receive = |field: &str, h: usize, depth: Tokens, deliver: Tokens| -> Tokens {
            let f = gfield(field, h);
            quote! {
                for _ in 0..#depth {
                    let ::core::option::Option::Some(item) = self.x.#f.pop() else { break };
                    got = true;
                    #deliver
                    self.propagate();
                }
            }
        };
        for h in (0..ng).filter(|&h| h != g) {
            if g == disp_g {
                svc_in.push(receive(
                    "rsp",
                    h,
                    quote!(#kernel::cross::RESPONSE_DEPTH),
                    quote! {
                        let (c, mut ctx) = self.#disp.split(&mut *self.bus);
                        <_ as #kernel::svc::DispatchService>::on_response(c, &mut ctx, &item);
                    },
                ));
            }
            if g == evlog_g {
                svc_in.push(receive(
                    "ev",
                    h,
                    quote!(#kernel::cross::EVENT_DEPTH),
                    quote! {
                        let (c, mut ctx) = self.#evlog.split(&mut *self.bus);
                        <_ as #kernel::svc::EventService>::on_event(c, &mut ctx, &item);
                    },
                ));
            }
            if g == prm_g {
                svc_in.push(receive(
                    "prm",
                    h,
                    quote!(#kernel::cross::PARAM_DEPTH),
                    quote! {
                        let (c, mut ctx) = self.#prmdb.split(&mut *self.bus);
                        <_ as #kernel::svc::ParamService>::stage(c, &mut ctx, item);
                    },
                ));
            }
        }
        let others: Vec<usize> = (0..ng).filter(|&h| h != g).collect();
        let drain = &drains[g];

        // The services' part of routing.
        let cmd_loop = if g == disp_g {
            quote! {
                // Commands waiting at the dispatcher go to their instance.
                for i in 0..=#kernel::svc::MAX_COMMANDS_PER_PASS {
                    if i == #kernel::svc::MAX_COMMANDS_PER_PASS {
                        // More may wait: route again.
                        self.bus.touch();
                        break;
                    }
                    let ::core::option::Option::Some((port, cmd)) = <_ as #kernel::svc::DispatchService>::next(&mut self.#disp.comp) else { break };
                    moved = true;
                    let found = self.dispatch_command(&cmd);
                    let (c, mut ctx) = self.#disp.split(&mut *self.bus);
                    <_ as #kernel::svc::DispatchService>::dispatched(c, &mut ctx, port, &cmd, found);
                }
            }
        } else {
            quote! {}
        };
        let out_of = |here: bool, call: Tokens, field: &str| -> Tokens {
            if here {
                call
            } else {
                let f = gfield(field, g);
                quote! {
                    if !self.x.#f.push(item) {
                        self.bus.drops.async_queue = self.bus.drops.async_queue.saturating_add(1);
                    }
                }
            }
        };
        let rsp_out = out_of(
            g == disp_g,
            quote! {
                let (c, mut ctx) = self.#disp.split(&mut *self.bus);
                <_ as #kernel::svc::DispatchService>::on_response(c, &mut ctx, &item);
            },
            "rsp",
        );
        let ev_out = out_of(
            g == evlog_g,
            quote! {
                let (c, mut ctx) = self.#evlog.split(&mut *self.bus);
                <_ as #kernel::svc::EventService>::on_event(c, &mut ctx, &item);
            },
            "ev",
        );
        let prm_out = out_of(
            g == prm_g,
            quote! {
                let (c, mut ctx) = self.#prmdb.split(&mut *self.bus);
                <_ as #kernel::svc::ParamService>::stage(c, &mut ctx, item);
            },
            "prm",
        );
        let pack = if g == tlm_g {
            let guards: Vec<Ident> = others.iter().map(|h| format_ident!("snap{}", h)).collect();
            let snaps: Vec<Ident> = others.iter().map(|h| gfield("tlm", *h)).collect();
            quote! {
                // The telemetry service packs when it asked to: this group's channels,
                // then the others' as they last published them.
                if <_ as #kernel::svc::TelemetryService>::wants_pack(&self.#tlmchan.comp) {
                    moved = true;
                    let now = self.bus.now;
                    #( let mut #guards = self.x.#snaps.lock(); )*
                    let slots = ::core::iter::empty()
                        #(.chain(self.#own_insts.tlm.as_mut().iter_mut()))*
                        #(.chain(#guards.iter_mut()))*;
                    <_ as #kernel::svc::TelemetryService>::pack(
                        &mut self.#tlmchan.comp, &mut self.#tlmchan.out, now, slots,
                    );
                    if !self.#tlmchan.out.is_empty() {
                        self.bus.touch();
                    }
                }
            }
        } else {
            quote! {}
        };
        let wants_pack = if g == tlm_g {
            quote! { || <_ as #kernel::svc::TelemetryService>::wants_pack(&self.#tlmchan.comp) }
        } else {
            quote! {}
        };
        let tlm_div = div_of[tlm_g];
        let publish = if g == tlm_g {
            quote! {}
        } else {
            let f = gfield("tlm", g);
            quote! {
                // The telemetry service's group reads this group's channels from its
                // snapshot: published before each of that group's cycles (or, when it was
                // being read, at the next cycle).
                if k % #tlm_div == 0 || *self.republish {
                    *self.republish = !self.x.#f.publish(
                        ::core::iter::empty() #(.chain(self.#own_insts.tlm.as_mut().iter_mut()))*,
                    );
                }
            }
        };
        let period_ns = div_of[g] * t.period.base10_parse::<u64>().unwrap_or(0) * 1000;
        let report = if g == rg_g {
            let reps: Vec<Tokens> = (0..ng)
                .map(|h| {
                    let p = div_of[h] * t.period.base10_parse::<u64>().unwrap_or(0) * 1000;
                    quote! {
                        if let ::core::option::Option::Some(s) = self.x.stats.get(#h) {
                            let s = s.load(#p);
                            let (c, mut ctx) = self.#rg.split(&mut *self.bus);
                            <_ as #kernel::svc::RateGroupService>::report(c, &mut ctx, #h, s);
                        }
                    }
                })
                .collect();
            quote! { #(#reps)* }
        } else {
            quote! {}
        };
        let fb_del = &fb_deliver[g];
        let rfns = &route_fns[g];
        let rts = &routes[g];
        let afns = &after_fns[g];
        let vdoc = format!(
            "Rate group {g} of `{name}` (every {} base ticks): its instances, its bus and the \
             record it shares with the other groups. What one group's thread touches; \
             [`{name}::groups`] splits the deployment into them.",
            div_of[g]
        );
        let bf = bus_field(g);
        view_defs.push(quote! {
            #[doc = #vdoc]
            #vis struct #vt #view_generics #where_clause {
                #(
                    #[doc = #own_docs]
                    pub #own_insts: &'a mut #kernel::component::Slot<#own_tys>,
                )*
                /// This group's bus.
                pub bus: &'a mut #kernel::Bus,
                #( #fb_names: &'a mut #fb_tys, )*
                x: &'a #cross_ty #ty_g,
                pending: &'a mut bool,
                republish: &'a mut bool,
                timer: fn() -> u64,
            }

            impl #view_impl_g #vt #view_ty_g #where_g {
                /// The group's index (fastest first).
                pub const INDEX: usize = #g;
                /// The group's divisor of the base rate.
                pub const DIVISOR: u64 = #div;

                /// Runs one cycle of the group at base tick `k`: the feedback of its last
                /// cycle, then what crossed into it from the other groups (commands, data,
                /// and for its services events, responses, parameter updates), then its
                /// members in order, each one's outputs routed before the next runs; then
                /// it records its time and publishes its telemetry and drop counters.
                pub fn run_cycle(&mut self, now: #kernel::Time, k: u64) {
                    self.cycle::<false, _>(now, k, |_, _| {});
                }

                /// [`run_cycle`](Self::run_cycle), calling `after` with the messages
                /// still undelivered in the group and the member's name after each member
                /// ran and was routed.
                pub fn run_cycle_traced<F: FnMut(usize, &'static str)>(&mut self, now: #kernel::Time, k: u64, after: F) {
                    self.cycle::<true, _>(now, k, after);
                }

                #[inline(always)]
                #[allow(unused_variables, unused_mut, clippy::modulo_one)]
                fn cycle<const TRACE: bool, F: FnMut(usize, &'static str)>(&mut self, now: #kernel::Time, k: u64, mut after: F) {
                    self.bus.now = now;
                    self.deliver_feedback();
                    self.drain();
                    let t0 = (self.timer)();
                    #(#members)*
                    let elapsed = (self.timer)().saturating_sub(t0);
                    if let ::core::option::Option::Some(s) = self.x.stats.get(#g) {
                        s.record(elapsed, #period_ns);
                    }
                    #report
                    self.settle();
                    #publish
                    if let ::core::option::Option::Some(d) = self.x.drops.get(#g) {
                        d.publish(&self.bus.drops);
                    }
                }

                /// Delivers what the group's feedback connections latched during its last
                /// cycle, each connection's messages routed onward before the next's.
                fn deliver_feedback(&mut self) {
                    #(#fb_del)*
                }

                /// Delivers what crossed into the group since its last cycle (bounded by
                /// each channel's depth), each item routed as it is delivered, and
                /// refreshes the other groups' drop counters on its bus. True if anything
                /// arrived.
                #[allow(unused_mut)]
                pub fn drain(&mut self) -> bool {
                    let mut got = false;
                    // What the other groups' components emitted, for this group's services
                    // (before the commands that came after it), then the commands for this
                    // group's instances, then the data crossing in.
                    #(#svc_in)*
                    #cmd_in
                    #(#drain)*
                    // The other groups' drop counters, summed again only when one of them
                    // published a change (their versions only grow).
                    let version = 0u32 #(.wrapping_add(self.x.drops.get(#others).map_or(0, |d| d.version())))*;
                    if version != self.bus.remote_version {
                        self.bus.remote_version = version;
                        let mut remote = #kernel::bus::DropCounters::default();
                        #(
                            if let ::core::option::Option::Some(d) = self.x.drops.get(#others) {
                                remote = remote.plus(&d.load());
                            }
                        )*
                        self.bus.remote = remote;
                    }
                    got
                }

                /// Runs the services if anything waits for them; otherwise nothing (the
                /// common case after a control member).
                #[inline]
                pub fn settle(&mut self) {
                    if *self.pending
                        || !self.bus.events.is_empty()
                        || !self.bus.responses.is_empty()
                        || !self.bus.params.is_empty()
                        #wants_pack
                    {
                        self.propagate();
                    }
                }

                #(#afns)*

                #(#rfns)*

                /// Routes until nothing moves (bounded by the routing-pass limit).
                pub fn propagate(&mut self) {
                    *self.pending = false;
                    for _ in 0..#kernel::topology::MAX_ROUTING_PASSES {
                        let before = self.bus.activity;
                        let moved = self.route_ports() | self.route_services();
                        // Done when nothing moved, or when what moved made nothing new.
                        if !moved || self.bus.activity == before {
                            return;
                        }
                    }
                    self.bus.drops.routing_bound = self.bus.drops.routing_bound.saturating_add(1);
                    // Commands may still wait at the dispatcher: look again after the next member.
                    *self.pending = true;
                }

                #[allow(unused_mut)]
                fn route_ports(&mut self) -> bool {
                    let mut moved = false;
                    #(#rts)*
                    moved
                }

                #[allow(unused_mut)]
                fn route_services(&mut self) -> bool {
                    let mut moved = false;
                    #cmd_loop
                    // Responses go back to the dispatcher.
                    let n = self.bus.responses.len();
                    for _ in 0..n {
                        let ::core::option::Option::Some(item) = self.bus.responses.pop() else { break };
                        moved = true;
                        #rsp_out
                    }
                    // Events go to the event log.
                    let n = self.bus.events.len();
                    for _ in 0..n {
                        let ::core::option::Option::Some(item) = self.bus.events.pop() else { break };
                        moved = true;
                        #ev_out
                    }
                    // Accepted parameter values are staged in the parameter database.
                    let n = self.bus.params.len();
                    for _ in 0..n {
                        let ::core::option::Option::Some(item) = self.bus.params.pop() else { break };
                        moved = true;
                        #prm_out
                    }
                    #pack
                    moved
                }

                /// Runs a command on the instance of this group its opcode belongs to;
                /// `false` if none here.
                #[allow(unused_variables)]
                fn run_command(&mut self, cmd: &#kernel::packet::CommandPacket) -> bool {
                    #(
                        if cmd.opcode >= #own_bases && cmd.opcode - #own_bases < #kernel::defs::INSTANCE_SPAN {
                            let (c, mut ctx) = self.#own_insts.split(&mut *self.bus);
                            let _ = #kernel::component::run_command(c, &mut ctx, cmd.opcode, cmd.seq, &cmd.args);
                            return true;
                        }
                    )*
                    false
                }

                /// Runs a command here, or hands it to its instance's group.
                #[allow(dead_code)]
                fn dispatch_command(&mut self, cmd: &#kernel::packet::CommandPacket) -> bool {
                    if self.run_command(cmd) {
                        return true;
                    }
                    #(#forward_cmd)*
                    false
                }

                /// Messages sent in the group and not yet delivered (its outboxes and its
                /// bus's queues: zero after each member's routing).
                pub fn undelivered(&self) -> usize {
                    0 #(+ self.#own_insts.out.len())*
                        + self.bus.events.len()
                        + self.bus.responses.len()
                        + self.bus.params.len()
                }
            }
        });
        let rp = format_ident!("__republish{}", g);
        let pd = format_ident!("__pending{}", g);
        view_builds.push(quote! {
            #vt {
                #( #own_insts, )*
                bus: #bf,
                #( #fb_names, )*
                x: &*__x,
                pending: #pd,
                republish: #rp,
                timer: *timer,
            }
        });
        let v = format_ident!("g{}", g);
        lockstep.push(quote! {
            if k % #div == 0 {
                #v.run_cycle(now, k);
            }
        });
        lockstep_traced.push(quote! {
            if k % #div == 0 {
                #v.run_cycle_traced(now, k, &mut after);
            }
        });
        propagate_all.push(quote! {
            #v.drain();
            #v.propagate();
        });
    }
    let views: Vec<Ident> = (0..ng).map(|g| format_ident!("g{}", g)).collect();
    let view_tys: Vec<Tokens> = (0..ng).map(view_ty).collect();
    let hook_fields: Vec<Ident> = views.clone();
    let hook_vars: Vec<Ident> = (0..ng).map(|g| format_ident!("h{}", g)).collect();
    let task_fns: Vec<Ident> = (0..ng).map(|g| format_ident!("f{}", g)).collect();
    let view_idx: Vec<usize> = (0..ng).collect();
    let mut hooks_generics = t.generics.clone();
    hooks_generics.params.insert(0, syn::parse_quote!('h));
    let (hooks_impl_g, hooks_ty_g, _) = hooks_generics.split_for_impl();
    let hook_docs: Vec<String> = (0..ng)
        .map(|g| format!("Called on rate group {g}'s thread before and after each of its cycles."))
        .collect();
    let pendings: Vec<Ident> = (0..ng).map(|g| format_ident!("__pending{}", g)).collect();
    let republishes: Vec<Ident> = (0..ng).map(|g| format_ident!("__republish{}", g)).collect();
    let other_buses: Vec<Ident> = (0..ng).filter(|&g| g != disp_g).map(bus_field).collect();
    let all_buses: Vec<Ident> = (0..ng).map(bus_field).collect();
    let inst_bus: Vec<Ident> = gi.iter().map(|&g| bus_field(g)).collect();
    let prm_bus = bus_field(prm_g);
    let disp_bus = bus_field(disp_g);
    let fb_all: Vec<&Ident> = fb_fields.iter().map(|(_, f, _)| f).collect();
    let fb_all_tys: Vec<&Tokens> = fb_fields.iter().map(|(_, _, t)| t).collect();
    let period_lit = &t.period;
    let div_lits: Vec<u64> = div_of.clone();
    let base_us: u64 = t.period.base10_parse().unwrap_or(0);
    let period_ns_lits: Vec<u64> = div_of.iter().map(|d| d * base_us * 1000).collect();

    let inst_strs: Vec<String> = insts.iter().map(ToString::to_string).collect();
    let ty_strs: Vec<String> = tys
        .iter()
        .map(|ty| quote!(#ty).to_string().replace(' ', ""))
        .collect();

    let generic = !t.generics.params.is_empty();
    let module_check = if generic {
        quote! {}
    } else {
        quote! { const _: () = #name::__CHECKS; }
    };
    let cross_doc = format!("What the rate groups of `{name}` share (see `kernel::cross`).");
    let hooks_doc = format!(
        "Per-group hooks of [`{name}::run_threaded`]: each, if set, runs on its group's thread \
         before and after each of the group's cycles, with the group's view (the test bed's \
         transports, for instance)."
    );

    Ok(quote! {
        #(#attrs)*
        #vis struct #name #generics #where_clause {
            #(
                #[doc = #inst_docs]
                pub #insts: #kernel::component::Slot<#tys>,
            )*
            #(#fb_all: #fb_all_tys,)*
            /// The bus of the dispatcher's rate group (each group has its own).
            pub bus: #kernel::Bus,
            #(#other_buses: #kernel::Bus,)*
            __x: ::std::boxed::Box<#cross_ty #ty_g>,
            #(#pendings: bool,)*
            #(#republishes: bool,)*
            /// Base ticks run so far.
            pub ticks: u64,
            /// Measures execution time in nanoseconds (a constant 0 by default, so that
            /// telemetry stays deterministic in simulated time).
            pub timer: fn() -> u64,
        }

        #[doc = #cross_doc]
        #[doc(hidden)]
        #vis struct #cross_ty #generics #where_clause {
            #(#cross_fields)*
            stats: [#kernel::cross::SharedStats; #ng],
            drops: [#kernel::cross::SharedDrops; #ng],
            __types: ::core::marker::PhantomData<fn() -> (#(#tys,)*)>,
        }

        #(#view_defs)*

        #[doc = #hooks_doc]
        #vis struct #hooks_ty #hooks_generics #where_clause {
            #(
                #[doc = #hook_docs]
                pub #hook_fields: ::core::option::Option<&'h mut (dyn FnMut(&mut #view_tys, #kernel::rt::Phase, u64) + Send)>,
            )*
        }

        impl #hooks_impl_g ::core::default::Default for #hooks_ty #hooks_ty_g #where_g {
            fn default() -> Self {
                Self { #(#hook_fields: ::core::option::Option::None,)* }
            }
        }

        /// The components of the deployment, one field per instance, named as in the
        /// topology (start-up: their constructors are the only place that may allocate).
        #vis struct #parts #generics #where_clause {
            #(
                #[doc = #inst_docs]
                pub #insts: #tys,
            )*
        }

        #module_check

        impl #impl_g #name #ty_g #where_g {
            /// The deployment's instances, for the dictionary.
            pub const INSTANCES: &'static [#kernel::topology::InstanceDef] = &[
                #(#kernel::topology::InstanceDef {
                    name: #inst_strs,
                    ty: #ty_strs,
                    base: #bases,
                    kind: <#tys as #kernel::Component>::KIND,
                    commands: <<#tys as #kernel::Component>::Cmd as #kernel::CommandSet>::DEFS,
                    events: <<#tys as #kernel::Component>::Event as #kernel::EventSet>::DEFS,
                    channels: <<#tys as #kernel::Component>::Tlm as #kernel::ChannelSet>::DEFS,
                    params: <<#tys as #kernel::Component>::Param as #kernel::ParamSet>::DEFS,
                    inputs: <#tys as #kernel::ports::Ports>::INPUTS,
                    outputs: <#tys as #kernel::ports::Ports>::OUTPUTS,
                    sched: <#tys as #kernel::ports::Ports>::SCHED,
                },)*
            ];

            /// The rate group each instance runs in (index into
            /// [`RATE_GROUPS`](Self::RATE_GROUPS)), in instance order: an instance outside
            /// every group runs in the group of its callers, or the dispatcher's.
            pub const INSTANCE_GROUPS: &'static [usize] = &[#(#group_idx),*];

            /// The deployment's connections, in declaration order.
            pub const CONNECTIONS: &'static [#kernel::ports::ConnectionDef] = &[#(#conn_defs),*];

            /// The rate groups, fastest first, each with its members in order.
            pub const RATE_GROUPS: &'static [#kernel::ports::RateGroupDef] = &[#(#group_defs),*];

            /// The rate groups' divisors of the base rate, fastest first.
            pub const RATE_DIVISORS: &'static [u64] = &[#(#divisors),*];

            /// The base period of the rate-group driver, in microseconds.
            pub const BASE_PERIOD_US: u64 = #period_lit;

            /// The whole deployment's description (instances, connections, schedule).
            pub const DEPLOYMENT: #kernel::topology::DeploymentDef = #kernel::topology::DeploymentDef {
                name: #name_str,
                instances: Self::INSTANCES,
                connections: Self::CONNECTIONS,
                rate_groups: Self::RATE_GROUPS,
                instance_groups: Self::INSTANCE_GROUPS,
                base_period_us: #period_lit,
            };

            /// The build-time checks of the wiring (see `kernel::topology`).
            const __CHECKS: () = {
                #kernel::topology::check(Self::INSTANCES);
                #(#checks)*
            };

            /// Builds the deployment from its components.
            pub fn new(parts: #parts #ty_g) -> Self {
                #[allow(clippy::let_unit_value)]
                let () = Self::__CHECKS;
                let #parts { #(mut #insts),* } = parts;
                #(
                    #kernel::Component::wired(&mut #insts, &#kernel::ports::Wiring {
                        instance: #inst_strs,
                        base: #bases,
                        connections: Self::CONNECTIONS,
                    });
                )*
                let __x = Self::__new_cross();
                let mut this = Self {
                    #(#insts: #kernel::component::Slot::new(#insts, #bases),)*
                    #(#fb_all: #kernel::Queue::new(),)*
                    #(#all_buses: #kernel::Bus::new(),)*
                    __x,
                    #(#pendings: false,)*
                    #(#republishes: false,)*
                    ticks: 0,
                    timer: || 0,
                };
                // Each group's telemetry snapshot starts as a copy of its slots (ids set).
                #(#snap_inits)*
                this
            }

            /// The record the groups share, on the heap (its channels are large; the
            /// deployment is built on a thread's stack in tests): in its own frame.
            #[inline(never)]
            fn __new_cross() -> ::std::boxed::Box<#cross_ty #ty_g> {
                ::std::boxed::Box::new(#cross_ty {
                    #(#cross_inits)*
                    stats: ::core::array::from_fn(|_| #kernel::cross::SharedStats::new()),
                    drops: ::core::array::from_fn(|_| #kernel::cross::SharedDrops::new()),
                    __types: ::core::marker::PhantomData,
                })
            }

            /// Splits the deployment into its rate groups' views (fastest first): what
            /// each group's thread owns.
            pub fn groups(&mut self) -> (#(#view_tys,)*) {
                let Self {
                    #(#insts,)*
                    #(#fb_all,)*
                    #(#all_buses,)*
                    __x,
                    #(#pendings,)*
                    #(#republishes,)*
                    ticks: _,
                    timer,
                } = self;
                (#(#view_builds,)*)
            }

            /// Starts the deployment: the parameter database loads its file, then every
            /// component gets its parameters.
            pub fn start(&mut self) {
                {
                    let (c, mut ctx) = self.#prmdb.split(&mut self.#prm_bus);
                    <_ as #kernel::svc::ParamService>::load(c, &mut ctx);
                }
                self.load_params();
            }

            /// Gives every component its parameters: the stored value where the parameter
            /// database has a valid one, else the default.
            pub fn load_params(&mut self) {
                #(
                    for (i, def) in <<#tys as #kernel::Component>::Param as #kernel::ParamSet>::DEFS.iter().enumerate() {
                        let stored = <_ as #kernel::svc::ParamService>::value(&self.#prmdb.comp, #bases + def.local);
                        let (c, mut ctx) = self.#insts.split(&mut self.#inst_bus);
                        let applied = match stored {
                            ::core::option::Option::Some(v) => #kernel::component::apply_param(c, &mut ctx, i, v).is_ok(),
                            ::core::option::Option::None => false,
                        };
                        if !applied {
                            let _ = #kernel::component::apply_param(c, &mut ctx, i, def.default);
                        }
                        if stored.is_some() && !applied {
                            let (db, mut ctx) = self.#prmdb.split(&mut self.#prm_bus);
                            <_ as #kernel::svc::ParamService>::rejected(db, &mut ctx, #bases + def.local);
                        }
                    }
                )*
                self.propagate();
            }

            /// Runs one base tick in lockstep: every rate group whose divisor divides the
            /// tick count runs one cycle, fastest first, in this one thread (simulated
            /// time: the same inputs give the same outputs, bit for bit).
            #[allow(clippy::modulo_one)]
            pub fn tick(&mut self, now: #kernel::Time) {
                let k = self.ticks;
                let (#(mut #views,)*) = self.groups();
                #(#lockstep)*
                self.ticks = k + 1;
            }

            /// [`tick`](Self::tick), calling `after` with the messages still undelivered
            /// in the member's group and the member's name (`instance` or
            /// `instance.phase`) after each member ran and its outputs were routed (for
            /// tests of the routing invariants).
            #[allow(clippy::modulo_one)]
            pub fn tick_traced<F: FnMut(usize, &'static str)>(&mut self, now: #kernel::Time, mut after: F) {
                let k = self.ticks;
                let (#(mut #views,)*) = self.groups();
                #(#lockstep_traced)*
                self.ticks = k + 1;
            }

            /// Runs `ticks` base ticks against the wall clock, each rate group on its own
            /// thread at its own priority (see `kernel::rt`); time tags start at `start`.
            /// `hooks` run on the groups' threads around their cycles. Returns what each
            /// group's driver achieved.
            pub fn run_threaded(
                &mut self,
                cfg: &#kernel::rt::RtConfig,
                start: #kernel::Time,
                ticks: u64,
                hooks: &mut #hooks_ty<'_, #(#ty_args),*>,
            ) -> #kernel::rt::RtReport
            where
                #(#tys: Send,)*
                #(<#tys as #kernel::Component>::Out: Send,)*
            {
                let k0 = self.ticks;
                let (#(mut #views,)*) = self.groups();
                let #hooks_ty { #(#hook_fields: #hook_vars,)* } = hooks;
                let shared = &g0.x.stats;
                #(
                    let mut #task_fns = {
                        let view = &mut #views;
                        let hook = #hook_vars;
                        move |k: u64| {
                            let now = start.add_micros(k.saturating_mul(#period_lit));
                            if let ::core::option::Option::Some(h) = hook.as_mut() {
                                h(view, #kernel::rt::Phase::Before, k0 + k);
                            }
                            view.run_cycle(now, k0 + k);
                            if let ::core::option::Option::Some(h) = hook.as_mut() {
                                h(view, #kernel::rt::Phase::After, k0 + k);
                            }
                        }
                    };
                )*
                let report = #kernel::rt::run_groups(
                    cfg,
                    ::std::time::Duration::from_micros(#period_lit),
                    ticks,
                    &mut [#(
                        #kernel::rt::GroupTask {
                            divisor: #div_lits,
                            stats: &shared[#view_idx],
                            cycle: &mut #task_fns,
                        },
                    )*],
                );
                self.ticks = k0 + ticks;
                report
            }

            /// Delivers everything everywhere now: each group drains what crossed into it
            /// and routes until nothing moves, twice (what one group forwards reaches the
            /// next). For commands and frames handed in between ticks.
            pub fn propagate(&mut self) {
                for _ in 0..2 {
                    let (#(mut #views,)*) = self.groups();
                    #(#propagate_all)*
                }
            }

            /// Hands a command to the dispatcher as if it came in on the dispatcher's
            /// input port `port` (0: the ground), and routes everything that follows.
            pub fn command(&mut self, port: #kernel::PortNum, cmd: #kernel::packet::CommandPacket) -> bool {
                self.#disp_bus.touch();
                let accepted = <_ as #kernel::svc::DispatchService>::accept(&mut self.#disp.comp, port, cmd);
                if !accepted {
                    self.#disp_bus.drops.async_queue = self.#disp_bus.drops.async_queue.saturating_add(1);
                }
                self.propagate();
                accepted
            }

            /// Every telemetry slot of the deployment, in instance order.
            pub fn telemetry(&self) -> impl Iterator<Item = &#kernel::TlmSlot> {
                ::core::iter::empty() #(.chain(self.#insts.telemetry().iter()))*
            }

            /// Messages sent and not yet delivered: every outbox, every group's bus
            /// queues and what waits between groups.
            pub fn undelivered(&self) -> usize {
                0 #(+ self.#insts.out.len())*
                    #(+ self.#all_buses.events.len() + self.#all_buses.responses.len() + self.#all_buses.params.len())*
                    #(#cross_lens)*
            }

            /// Everything dropped anywhere in the deployment (every group's bus), as one
            /// total.
            pub fn total_dropped(&self) -> u64 {
                0 #(+ self.#all_buses.total_dropped())*
            }

            /// What each rate group recorded of its cycles so far, fastest first.
            pub fn group_stats(&self) -> [#kernel::svc::GroupStats; #ng] {
                let periods: [u64; #ng] = [#(#period_ns_lits),*];
                ::core::array::from_fn(|g| match (self.__x.stats.get(g), periods.get(g)) {
                    (::core::option::Option::Some(s), ::core::option::Option::Some(&p)) => s.load(p),
                    _ => #kernel::svc::GroupStats::default(),
                })
            }
        }
    })
}

/// Declares a component's parameters, once: `Variant = LOCAL_ID: scalar = DEFAULT,
/// range(MIN, MAX) [in "unit"]`. Generates the parameter enum (one variant per parameter,
/// carrying its value: what `PRM_SET` hands the component), its descriptors, and the
/// component's typed parameter struct `{Enum}s` with one snake_case field per parameter,
/// its declared defaults (`DEFAULTS`, `Default`) and `apply`. See `kernel::params!`.
#[proc_macro]
pub fn params(input: TokenStream) -> TokenStream {
    let p = syn::parse_macro_input!(input as ParamsDecl);
    expand_params(&p).into()
}

struct ParamsDecl {
    attrs: Vec<Attribute>,
    vis: Visibility,
    name: Ident,
    items: Vec<ParamItem>,
}

struct ParamItem {
    docs: Vec<Attribute>,
    variant: Ident,
    id: LitInt,
    ty: Ident,
    default: syn::Expr,
    min: syn::Expr,
    max: syn::Expr,
    unit: Option<syn::LitStr>,
}

impl Parse for ParamsDecl {
    fn parse(input: ParseStream) -> syn::Result<Self> {
        let attrs = input.call(Attribute::parse_outer)?;
        let vis: Visibility = input.parse()?;
        input.parse::<Token![enum]>()?;
        let name: Ident = input.parse()?;
        let body;
        braced!(body in input);
        let mut items = Vec::new();
        while !body.is_empty() {
            let docs = body.call(Attribute::parse_outer)?;
            let variant: Ident = body.parse()?;
            body.parse::<Token![=]>()?;
            let id: LitInt = body.parse()?;
            body.parse::<Token![:]>()?;
            let ty: Ident = body.parse()?;
            body.parse::<Token![=]>()?;
            let default = parse_value(&body)?;
            body.parse::<Token![,]>()?;
            keyword(&body, "range")?;
            let r;
            parenthesized!(r in body);
            let min = parse_value(&r)?;
            r.parse::<Token![,]>()?;
            let max = parse_value(&r)?;
            let unit = if body.peek(Token![in]) {
                body.parse::<Token![in]>()?;
                Some(body.parse::<syn::LitStr>()?)
            } else {
                None
            };
            items.push(ParamItem {
                docs,
                variant,
                id,
                ty,
                default,
                min,
                max,
                unit,
            });
            if body.is_empty() {
                break;
            }
            body.parse::<Token![,]>()?;
        }
        Ok(Self {
            attrs,
            vis,
            name,
            items,
        })
    }
}

/// A literal, possibly negative, or `true`/`false`.
fn parse_value(input: ParseStream) -> syn::Result<syn::Expr> {
    if input.peek(Token![-]) {
        let minus: Token![-] = input.parse()?;
        let lit: syn::Lit = input.parse()?;
        return Ok(syn::parse_quote!(#minus #lit));
    }
    let lit: syn::Lit = input.parse()?;
    Ok(syn::parse_quote!(#lit))
}

/// `ForceKp` -> `force_kp`, `AlphaEDeg` -> `alpha_e_deg`, `FNom` -> `f_nom`.
fn snake(name: &str) -> String {
    let chars: Vec<char> = name.chars().collect();
    let mut out = String::new();
    for (i, &ch) in chars.iter().enumerate() {
        if i > 0 && ch.is_uppercase() {
            let prev = chars[i - 1];
            let next_lower = chars.get(i + 1).is_some_and(|c| c.is_lowercase());
            if prev.is_lowercase() || prev.is_ascii_digit() || (prev.is_uppercase() && next_lower) {
                out.push('_');
            }
        }
        out.extend(ch.to_lowercase());
    }
    out
}

fn expand_params(p: &ParamsDecl) -> Tokens {
    let attrs = &p.attrs;
    let vis = &p.vis;
    let name = &p.name;
    let values = format_ident!("{}s", name);
    let variants: Vec<&Ident> = p.items.iter().map(|i| &i.variant).collect();
    let docs: Vec<&Vec<Attribute>> = p.items.iter().map(|i| &i.docs).collect();
    let tys: Vec<&Ident> = p.items.iter().map(|i| &i.ty).collect();
    let ids: Vec<&LitInt> = p.items.iter().map(|i| &i.id).collect();
    let defaults: Vec<&syn::Expr> = p.items.iter().map(|i| &i.default).collect();
    let mins: Vec<&syn::Expr> = p.items.iter().map(|i| &i.min).collect();
    let maxs: Vec<&syn::Expr> = p.items.iter().map(|i| &i.max).collect();
    let units: Vec<String> = p
        .items
        .iter()
        .map(|i| i.unit.as_ref().map(syn::LitStr::value).unwrap_or_default())
        .collect();
    let names: Vec<String> = variants.iter().map(ToString::to_string).collect();
    let fields: Vec<Ident> = p
        .items
        .iter()
        .map(|i| format_ident!("{}", snake(&i.variant.to_string())))
        .collect();
    let doc_strs: Vec<Tokens> = p
        .items
        .iter()
        .map(|i| {
            let lines: Vec<Tokens> = i
                .docs
                .iter()
                .filter_map(|a| match &a.meta {
                    syn::Meta::NameValue(nv) if nv.path.is_ident("doc") => {
                        let v = &nv.value;
                        Some(quote!(#v))
                    }
                    _ => None,
                })
                .collect();
            quote!(concat!(#(#lines),*))
        })
        .collect();
    let indices: Vec<usize> = (0..p.items.len()).collect();
    let values_doc = format!(
        "The values of [`{name}`]'s parameters, one field each: what the component works \
         with. `DEFAULTS` (and `Default`) hold the declared defaults; `apply` takes one \
         accepted value."
    );
    quote! {
        #(#attrs)*
        #[derive(Clone, Copy, Debug, PartialEq)]
        #vis enum #name {
            #( #(#docs)* #variants(#tys), )*
        }

        impl ::kernel::ParamSet for #name {
            const DEFS: &'static [::kernel::ParamDef] = &[
                #(::kernel::ParamDef {
                    local: #ids,
                    name: #names,
                    ty: <#tys as ::kernel::Scalar>::TYPE,
                    default: ::kernel::value::ConstValue::<#tys>(#defaults).value(),
                    min: ::kernel::value::ConstValue::<#tys>(#mins).value(),
                    max: ::kernel::value::ConstValue::<#tys>(#maxs).value(),
                    unit: #units,
                    doc: #doc_strs,
                },)*
            ];

            fn from_value(index: usize, v: &::kernel::Value) -> ::core::option::Option<Self> {
                match index {
                    #(#indices => <#tys as ::kernel::Scalar>::from_value(v).map(Self::#variants),)*
                    _ => ::core::option::Option::None,
                }
            }

            fn index(&self) -> usize {
                match self {
                    #(Self::#variants(_) => #indices,)*
                }
            }

            fn value(&self) -> ::kernel::Value {
                match self {
                    #(Self::#variants(v) => ::kernel::Value::from(*v),)*
                }
            }
        }

        #[doc = #values_doc]
        #[derive(Clone, Copy, Debug, PartialEq)]
        #vis struct #values {
            #( #(#docs)* pub #fields: #tys, )*
        }

        impl #values {
            /// The declared defaults.
            pub const DEFAULTS: Self = Self { #(#fields: #defaults,)* };

            /// Takes one accepted parameter value.
            pub fn apply(&mut self, p: #name) {
                match p {
                    #(#name::#variants(v) => self.#fields = v,)*
                }
            }
        }

        impl ::core::default::Default for #values {
            fn default() -> Self {
                Self::DEFAULTS
            }
        }
    }
}
