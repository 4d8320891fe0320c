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
                let feedback = if cb.peek(Ident) {
                    Some(keyword(&cb, "feedback")?)
                } else {
                    None
                };
                let span = port.span().join(dp.span()).unwrap_or_else(|| port.span());
                conns.push(Conn {
                    port,
                    sp,
                    queued,
                    dst,
                    handler,
                    dp,
                    feedback,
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

    // Connections: syntactic checks.
    let mut out_used: BTreeMap<(String, String, String, String), Span> = BTreeMap::new();
    for inst in &t.instances {
        for c in &inst.conns {
            let dst = c.dst.to_string();
            if !index.contains_key(&dst) {
                errors.push(err(c.dst.span(), format!("no instance `{dst}`")));
                continue;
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
    let ty_of = |n: &Ident| -> &Type { &t.instances[index[&n.to_string()]].ty };

    let insts: Vec<&Ident> = t.instances.iter().map(|i| &i.name).collect();
    let tys: Vec<&Type> = t.instances.iter().map(|i| &i.ty).collect();
    let bases: Vec<&LitInt> = t.instances.iter().map(|i| &i.base).collect();
    let inst_docs: Vec<String> = insts
        .iter()
        .map(|i| format!("The `{i}` instance."))
        .collect();

    // Feedback latches.
    let mut fb_fields = Vec::new();
    let mut fb_inits = Vec::new();
    let mut fb_deliver = Vec::new();
    // Checks and descriptors.
    let mut checks = Vec::new();
    let mut conn_defs = Vec::new();
    // Routing per source instance.
    let mut routes = Vec::new();
    let mut route_fns = Vec::new();
    let mut sources: BTreeMap<String, Vec<(String, String, Span)>> = BTreeMap::new();

    let mut fb_n = 0usize;
    for inst in &t.instances {
        let src = &inst.name;
        let src_ty = &inst.ty;
        let mut arms = Vec::new();
        for c in &inst.conns {
            let dst = &c.dst;
            let dst_ty = ty_of(dst);
            let port = &c.port;
            let handler = &c.handler;
            let sp = &c.sp;
            let dp = &c.dp;
            let queued = c.queued;
            let feedback = c.feedback.is_some();
            let (src_s, port_s, dst_s, handler_s) = (
                src.to_string(),
                port.to_string(),
                dst.to_string(),
                handler.to_string(),
            );
            let mark = if disp == dst_s {
                quote!(self.__svc_pending = true;)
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
                }
            });
            if feedback {
                let field = format_ident!("__feedback{}", fb_n);
                fb_n += 1;
                fb_fields.push(quote! {
                    #field: #kernel::Queue<<#src_ty as #kernel::Component>::Out, { #kernel::topology::FEEDBACK_DEPTH }>,
                });
                fb_inits.push(quote! { #field: #kernel::Queue::new(), });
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
                let after_dst = format_ident!("route_after_{}", dst);
                fb_deliver.push(quote_spanned! {c.span=>
                    {
                        let mut delivered = false;
                        for _ in 0..#kernel::topology::FEEDBACK_DEPTH {
                            let ::core::option::Option::Some(msg) = self.#field.pop() else { break };
                            delivered = true;
                            if let ::core::option::Option::Some((_, v)) = msg.#port() {
                                let (c, mut ctx) = self.#dst.split(&mut self.bus);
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
                            let (c, mut ctx) = self.#dst.split(&mut self.bus);
                            c.#handler(&mut ctx, #dp, v);
                        }
                    }
                });
            }
        }
        let route_fn = format_ident!("__route_{}", src);
        routes.push(quote! { moved |= self.#route_fn(); });
        route_fns.push(quote! {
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
    // connections reach, in a topological order of the sync graph (each routed once, after
    // everything that feeds it); then the services if the bus holds anything for them.
    // A service member, or a member whose reach has a cycle, routes everything instead.
    let n_inst = t.instances.len();
    let mut succ: Vec<Vec<usize>> = vec![Vec::new(); n_inst];
    for (i, inst) in t.instances.iter().enumerate() {
        for c in &inst.conns {
            if !c.queued && c.feedback.is_none() {
                let d = index[&c.dst.to_string()];
                if !succ[i].contains(&d) {
                    succ[i].push(d);
                }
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
    let mut after_fns = Vec::new();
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
        let body = if cyclic || service_names.contains(&inst.name.to_string()) {
            quote! { self.propagate(); }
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
        after_fns.push(quote! {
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

    // The schedule.
    let mut group_code = Vec::new();
    let mut group_defs = Vec::new();
    let mut divisors = Vec::new();
    for group in &t.groups {
        let div = &group.div;
        divisors.push(div.clone());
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
                    let (c, mut ctx) = self.#inst.split(&mut self.bus);
                    #call
                }
                self.#after_fn();
                after(self, #label);
            });
        }
        group_defs.push(quote! {
            #kernel::ports::RateGroupDef { divisor: #div, members: &[#(#member_defs),*] }
        });
        group_code.push(quote! {
            if k % #div == 0 {
                let t0 = (self.timer)();
                #(#members)*
                let elapsed = (self.timer)().saturating_sub(t0);
                let (c, mut ctx) = self.#rg.split(&mut self.bus);
                <_ as #kernel::svc::RateGroupService>::record(
                    c, &mut ctx, group, elapsed, #div * Self::BASE_PERIOD_US * 1000,
                );
                self.settle();
            }
            group += 1;
        });
    }
    let period_lit = &t.period;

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

    Ok(quote! {
        #(#attrs)*
        #vis struct #name #generics #where_clause {
            #(
                #[doc = #inst_docs]
                pub #insts: #kernel::component::Slot<#tys>,
            )*
            #(#fb_fields)*
            /// The deployment's bus.
            pub bus: #kernel::Bus,
            /// Something was delivered to the dispatcher since the services last ran.
            __svc_pending: bool,
            /// Rate-group ticks so far.
            pub ticks: u64,
            /// Measures execution time in nanoseconds (a constant 0 by default, so that
            /// telemetry stays deterministic in simulated time).
            pub timer: fn() -> u64,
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
                Self {
                    #(#insts: #kernel::component::Slot::new(#insts, #bases),)*
                    #(#fb_inits)*
                    bus: #kernel::Bus::new(),
                    __svc_pending: false,
                    ticks: 0,
                    timer: || 0,
                }
            }

            /// Starts the deployment: the parameter database loads its file, then every
            /// component gets its parameters.
            pub fn start(&mut self) {
                {
                    let (c, mut ctx) = self.#prmdb.split(&mut self.bus);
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
                        let (c, mut ctx) = self.#insts.split(&mut self.bus);
                        let applied = match stored {
                            ::core::option::Option::Some(v) => #kernel::component::apply_param(c, &mut ctx, i, v).is_ok(),
                            ::core::option::Option::None => false,
                        };
                        if !applied {
                            let _ = #kernel::component::apply_param(c, &mut ctx, i, def.default);
                        }
                        if stored.is_some() && !applied {
                            let (db, mut ctx) = self.#prmdb.split(&mut self.bus);
                            <_ as #kernel::svc::ParamService>::rejected(db, &mut ctx, #bases + def.local);
                        }
                    }
                )*
                self.propagate();
            }

            /// Runs one base tick: the feedback connections' messages of the previous
            /// cycle are delivered, then every rate group whose divisor divides the tick
            /// count runs, fastest first; each member dispatched (its async queues drained)
            /// and scheduled, everything it sent routed before the next member runs.
            pub fn tick(&mut self, now: #kernel::Time) {
                self.tick_traced(now, |_, _| {});
            }

            /// [`tick`](Self::tick), calling `after` with the deployment and the member's
            /// name (`instance` or `instance.phase`) after each member ran and its outputs
            /// were routed (for tests of the routing invariants).
            #[allow(clippy::modulo_one, unused_assignments)]
            pub fn tick_traced<F: FnMut(&Self, &'static str)>(&mut self, now: #kernel::Time, mut after: F) {
                self.bus.now = now;
                self.deliver_feedback();
                let k = self.ticks;
                let mut group = 0usize;
                #(#group_code)*
                let _ = group;
                self.ticks = k + 1;
            }

            /// Delivers what the feedback connections latched during the previous cycle,
            /// each connection's messages routed onward before the next connection's.
            fn deliver_feedback(&mut self) {
                #(#fb_deliver)*
            }

            /// Runs the services if anything waits for them (events, responses, parameter
            /// updates, commands at the dispatcher, a telemetry packing that is due);
            /// otherwise nothing (the common case after a control member).
            #[inline]
            pub fn settle(&mut self) {
                if self.__svc_pending
                    || !self.bus.events.is_empty()
                    || !self.bus.responses.is_empty()
                    || !self.bus.params.is_empty()
                    || <_ as #kernel::svc::TelemetryService>::wants_pack(&self.#tlmchan.comp)
                {
                    self.propagate();
                }
            }

            #(#after_fns)*

            #(#route_fns)*

            /// Hands a command to the dispatcher as if it came in on the dispatcher's
            /// input port `port` (0: the ground), and routes everything that follows.
            pub fn command(&mut self, port: #kernel::PortNum, cmd: #kernel::packet::CommandPacket) -> bool {
                self.bus.touch();
                let accepted = <_ as #kernel::svc::DispatchService>::accept(&mut self.#disp.comp, port, cmd);
                if !accepted {
                    self.bus.drops.async_queue = self.bus.drops.async_queue.saturating_add(1);
                }
                self.propagate();
                accepted
            }

            /// Routes until nothing moves (bounded by the routing-pass limit).
            pub fn propagate(&mut self) {
                self.__svc_pending = false;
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
                self.__svc_pending = true;
            }

            fn route_ports(&mut self) -> bool {
                let mut moved = false;
                #(#routes)*
                moved
            }

            fn route_services(&mut self) -> bool {
                let mut moved = false;
                // Commands waiting at the dispatcher go to their instance.
                for i in 0..=#kernel::svc::MAX_COMMANDS_PER_PASS {
                    if i == #kernel::svc::MAX_COMMANDS_PER_PASS {
                        // More may wait: route again.
                        self.bus.touch();
                        break;
                    }
                    let ::core::option::Option::Some((port, cmd)) = <_ as #kernel::svc::DispatchService>::next(&mut self.#disp.comp) else { break };
                    moved = true;
                    let found = self.run_command(&cmd);
                    let (c, mut ctx) = self.#disp.split(&mut self.bus);
                    <_ as #kernel::svc::DispatchService>::dispatched(c, &mut ctx, port, &cmd, found);
                }
                // Responses go back to the dispatcher.
                let n = self.bus.responses.len();
                for _ in 0..n {
                    let ::core::option::Option::Some(r) = self.bus.responses.pop() else { break };
                    moved = true;
                    let (c, mut ctx) = self.#disp.split(&mut self.bus);
                    <_ as #kernel::svc::DispatchService>::on_response(c, &mut ctx, &r);
                }
                // Events go to the event log.
                let n = self.bus.events.len();
                for _ in 0..n {
                    let ::core::option::Option::Some(e) = self.bus.events.pop() else { break };
                    moved = true;
                    let (c, mut ctx) = self.#evlog.split(&mut self.bus);
                    <_ as #kernel::svc::EventService>::on_event(c, &mut ctx, &e);
                }
                // Accepted parameter values are staged in the parameter database.
                let n = self.bus.params.len();
                for _ in 0..n {
                    let ::core::option::Option::Some(p) = self.bus.params.pop() else { break };
                    moved = true;
                    let (c, mut ctx) = self.#prmdb.split(&mut self.bus);
                    <_ as #kernel::svc::ParamService>::stage(c, &mut ctx, p);
                }
                // The telemetry service packs when it asked to; its packets are new
                // activity, routed in this same propagation.
                if <_ as #kernel::svc::TelemetryService>::wants_pack(&self.#tlmchan.comp) {
                    moved = true;
                    let now = self.bus.now;
                    let slots = ::core::iter::empty() #(.chain(self.#insts.tlm.as_mut().iter_mut()))*;
                    <_ as #kernel::svc::TelemetryService>::pack(
                        &mut self.#tlmchan.comp, &mut self.#tlmchan.out, now, slots,
                    );
                    if !self.#tlmchan.out.is_empty() {
                        self.bus.touch();
                    }
                }
                moved
            }

            /// Runs a command on the instance its opcode belongs to; `false` if none.
            fn run_command(&mut self, cmd: &#kernel::packet::CommandPacket) -> bool {
                #(
                    if cmd.opcode >= #bases && cmd.opcode - #bases < #kernel::defs::INSTANCE_SPAN {
                        let (c, mut ctx) = self.#insts.split(&mut self.bus);
                        let _ = #kernel::component::run_command(c, &mut ctx, cmd.opcode, cmd.seq, &cmd.args);
                        return true;
                    }
                )*
                false
            }

            /// Every telemetry slot of the deployment, in instance order.
            pub fn telemetry(&self) -> impl Iterator<Item = &#kernel::TlmSlot> {
                ::core::iter::empty() #(.chain(self.#insts.telemetry().iter()))*
            }

            /// Messages sent and not yet delivered: every outbox and the bus's queues
            /// (zero after each member's routing: the run-to-completion invariant).
            pub fn undelivered(&self) -> usize {
                0 #(+ self.#insts.out.len())*
                    + self.bus.events.len()
                    + self.bus.responses.len()
                    + self.bus.params.len()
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
