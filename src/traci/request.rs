//! Typed requests: each knows how to encode itself, what its reply holds, and how to turn that reply
//! into its output. Domain modules build these; the client sends them alone or pipelined.

use super::codec::Writer;
use super::constants as c;
use super::response::{Expect, Reply, SubscriptionResponse};
use super::value::{FromValue, TypeMismatch, Value};
use std::marker::PhantomData;

/// One TraCI command with a typed output.
pub trait Request {
    /// What the command returns once its reply is decoded.
    type Output;
    /// `domain.variable("object")`, for error messages.
    fn describe(&self) -> String;
    /// Command id and content (without the command framing).
    fn encode(&self, w: &mut Writer) -> u8;
    /// What the reply to this command holds, so that it can be decoded.
    fn expect(&self) -> Expect;
    /// Turns the decoded reply into the output; a [`TypeMismatch`] when it holds something else.
    fn output(reply: Reply) -> Result<Self::Output, TypeMismatch>;
}

fn describe(name: &str, object: &str) -> String {
    if object.is_empty() {
        format!("{name}()")
    } else {
        format!("{name}({object:?})")
    }
}

/// A variable getter: `CMD_GET_<DOMAIN>_VARIABLE`, variable id, object id, optional parameter.
#[derive(Debug, Clone)]
pub struct Get<T> {
    /// `domain.variable`, e.g. `"vehicle.speed"`, for error messages.
    pub name: &'static str,
    /// `CMD_GET_<DOMAIN>_VARIABLE`.
    pub command: u8,
    /// The variable's code, e.g. `VAR_SPEED`.
    pub var: u8,
    /// The object's ID; empty for a domain-wide variable (`vehicle.ids`).
    pub object: String,
    /// The argument some TraCI variables take after the ID (the key of `getParameter`, the other
    /// lane of `lane.getFoes`).
    pub param: Option<Value>,
    _out: PhantomData<fn() -> T>,
}

impl<T> Get<T> {
    /// A getter of `var` of `object`, with no parameter.
    pub fn new(name: &'static str, command: u8, var: u8, object: impl Into<String>) -> Self {
        Self { name, command, var, object: object.into(), param: None, _out: PhantomData }
    }

    /// The same getter with `param` as its argument.
    pub fn with_param(mut self, param: Value) -> Self {
        self.param = Some(param);
        self
    }
}

impl<T: FromValue> Request for Get<T> {
    type Output = T;
    fn describe(&self) -> String {
        describe(self.name, &self.object)
    }
    fn encode(&self, w: &mut Writer) -> u8 {
        w.u8(self.var).string(&self.object);
        if let Some(p) = &self.param {
            p.encode(w);
        }
        self.command
    }
    fn expect(&self) -> Expect {
        Expect::Get { response: self.command + 0x10, var: self.var, object: self.object.clone() }
    }
    fn output(reply: Reply) -> Result<T, TypeMismatch> {
        match reply {
            Reply::Value(v) => T::from_value(v),
            other => Err(TypeMismatch { expected: "a value", found: format!("{other:?}") }),
        }
    }
}

/// A variable setter: `CMD_SET_<DOMAIN>_VARIABLE`, variable id, object id, typed value.
#[derive(Debug, Clone)]
pub struct Set {
    /// `domain.variable`, e.g. `"vehicle.set_speed"`, for error messages.
    pub name: &'static str,
    /// `CMD_SET_<DOMAIN>_VARIABLE`.
    pub command: u8,
    /// The variable's code, e.g. `VAR_SPEED`.
    pub var: u8,
    /// The object's ID.
    pub object: String,
    /// The new value (a compound for setters with several arguments).
    pub value: Value,
}

impl Set {
    /// A setter of `var` of `object` to `value`.
    pub fn new(name: &'static str, command: u8, var: u8, object: impl Into<String>, value: Value) -> Self {
        Self { name, command, var, object: object.into(), value }
    }
}

fn status_only(reply: Reply) -> Result<(), TypeMismatch> {
    match reply {
        Reply::Ok => Ok(()),
        other => Err(TypeMismatch { expected: "status only", found: format!("{other:?}") }),
    }
}

impl Request for Set {
    type Output = ();
    fn describe(&self) -> String {
        describe(self.name, &self.object)
    }
    fn encode(&self, w: &mut Writer) -> u8 {
        w.u8(self.var).string(&self.object);
        self.value.encode(w);
        self.command
    }
    fn expect(&self) -> Expect {
        Expect::Status
    }
    fn output(reply: Reply) -> Result<(), TypeMismatch> {
        status_only(reply)
    }
}

/// A command whose content is fixed bytes and whose reply is the status alone (load, close, filters).
#[derive(Debug, Clone)]
pub struct Control {
    /// The command's name, e.g. `"simulation.load"`, for error messages.
    pub name: &'static str,
    /// The command's code, e.g. `CMD_LOAD`.
    pub command: u8,
    /// The command's content, already encoded.
    pub content: Vec<u8>,
}

impl Request for Control {
    type Output = ();
    fn describe(&self) -> String {
        self.name.to_string()
    }
    fn encode(&self, w: &mut Writer) -> u8 {
        w.bytes(&self.content);
        self.command
    }
    fn expect(&self) -> Expect {
        Expect::Status
    }
    fn output(reply: Reply) -> Result<(), TypeMismatch> {
        status_only(reply)
    }
}

/// `simulationStep(target)`: advance one step (`target == 0`) or up to `target` seconds.
/// Its output is the results of every subscription, delivered with the step.
#[derive(Debug, Clone, Copy)]
pub struct Step {
    /// Simulation time to advance to, s; 0 advances one step.
    pub target: f64,
}

impl Request for Step {
    type Output = Vec<SubscriptionResponse>;
    fn describe(&self) -> String {
        format!("simulation.step({})", self.target)
    }
    fn encode(&self, w: &mut Writer) -> u8 {
        w.f64(self.target);
        c::CMD_SIMSTEP
    }
    fn expect(&self) -> Expect {
        Expect::Step
    }
    fn output(reply: Reply) -> Result<Self::Output, TypeMismatch> {
        match reply {
            Reply::Step(subs) => Ok(subs),
            other => Err(TypeMismatch { expected: "step results", found: format!("{other:?}") }),
        }
    }
}

/// `getVersion`: `(api level, "SUMO x.y.z")`.
#[derive(Debug, Clone, Copy)]
pub struct GetVersion;

impl Request for GetVersion {
    type Output = (i32, String);
    fn describe(&self) -> String {
        "getVersion".into()
    }
    fn encode(&self, _: &mut Writer) -> u8 {
        c::CMD_GETVERSION
    }
    fn expect(&self) -> Expect {
        Expect::Version
    }
    fn output(reply: Reply) -> Result<Self::Output, TypeMismatch> {
        match reply {
            Reply::Version { api, identifier } => Ok((api, identifier)),
            other => Err(TypeMismatch { expected: "version", found: format!("{other:?}") }),
        }
    }
}

/// What a subscription is centred on and what it collects.
#[derive(Debug, Clone, PartialEq)]
pub enum SubscriptionKind {
    /// Variables of the object itself.
    Variables,
    /// Objects of `domain` (a `CMD_GET_*_VARIABLE` code) within `range` metres of the object.
    Context {
        /// The domain of the objects collected (a `CMD_GET_*_VARIABLE` code).
        domain: u8,
        /// Radius around the object, m.
        range: f64,
    },
}

/// A variable or context subscription. Results arrive with every following step until `end` (s).
/// With no variables it unsubscribes.
#[derive(Debug, Clone)]
pub struct Subscribe {
    /// `domain.subscribe` or `domain.subscribe_context`, for error messages.
    pub name: &'static str,
    /// `CMD_SUBSCRIBE_<DOMAIN>_VARIABLE` or `_CONTEXT`.
    pub command: u8,
    /// The subscribed object's ID (the centre of a context subscription).
    pub object: String,
    /// Variables of the object itself, or of the objects around it.
    pub kind: SubscriptionKind,
    /// Codes of the variables to report, e.g. `VAR_SPEED`; none unsubscribes.
    pub vars: Vec<u8>,
    /// Simulation time the subscription starts at, s (`INVALID_DOUBLE_VALUE`: now).
    pub begin: f64,
    /// Simulation time the subscription ends at, s (`INVALID_DOUBLE_VALUE`: never).
    pub end: f64,
}

impl Subscribe {
    /// Subscribes for the whole simulation (SUMO's `INVALID_DOUBLE_VALUE` bounds).
    pub fn new(
        name: &'static str,
        command: u8,
        object: impl Into<String>,
        kind: SubscriptionKind,
        vars: &[u8],
    ) -> Self {
        let object = object.into();
        Self {
            name,
            command,
            object,
            kind,
            vars: vars.to_vec(),
            begin: c::INVALID_DOUBLE_VALUE,
            end: c::INVALID_DOUBLE_VALUE,
        }
    }
}

impl Request for Subscribe {
    /// `None` when unsubscribing (no variables: SUMO answers with the status only).
    type Output = Option<SubscriptionResponse>;
    fn describe(&self) -> String {
        describe(self.name, &self.object)
    }
    fn encode(&self, w: &mut Writer) -> u8 {
        w.f64(self.begin).f64(self.end).string(&self.object);
        if let SubscriptionKind::Context { domain, range } = self.kind {
            w.u8(domain).f64(range);
        }
        w.u8(u8::try_from(self.vars.len()).expect("at most 255 subscribed variables"));
        for v in &self.vars {
            w.u8(*v);
        }
        self.command
    }
    fn expect(&self) -> Expect {
        match self.vars.is_empty() {
            true => Expect::Status,
            false => Expect::Subscribe { response: self.command + 0x10, object: self.object.clone() },
        }
    }
    fn output(reply: Reply) -> Result<Self::Output, TypeMismatch> {
        match reply {
            Reply::Subscription(s) => Ok(Some(s)),
            Reply::Ok => Ok(None),
            other => Err(TypeMismatch { expected: "subscription results", found: format!("{other:?}") }),
        }
    }
}
