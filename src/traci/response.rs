//! Decoding SUMO's replies: per command a status response, then whatever that command returns
//! (a value, subscription results, the version). Pure: works on a received message body.

use super::codec::{DecodeError, Reader};
use super::constants as c;
use super::value::{FromValue, TypeMismatch, Value};

/// What a command's reply holds after its status response; the pipeline records one per command.
#[derive(Debug, Clone, PartialEq)]
pub enum Expect {
    /// Only the status (setters, load, close, filters, subscriptions without variables).
    Status,
    /// A get-response command `response` carrying `var` of `object`.
    Get {
        /// The response command's code (`RESPONSE_GET_<DOMAIN>_VARIABLE`).
        response: u8,
        /// The variable's code.
        var: u8,
        /// The object's ID.
        object: String,
    },
    /// `simulationStep`: a count, then that many subscription responses.
    Step,
    /// A (context) subscription with variables answers with its first results.
    Subscribe {
        /// The response command's code (`RESPONSE_SUBSCRIBE_<DOMAIN>_VARIABLE` or `_CONTEXT`).
        response: u8,
        /// The subscribed object's ID.
        object: String,
    },
    /// `getVersion`: API level and SUMO's identifier.
    Version,
}

/// A successful command's payload.
#[derive(Debug, Clone, PartialEq)]
pub enum Reply {
    /// The status alone: the command was executed.
    Ok,
    /// A getter's value.
    Value(Value),
    /// A step's results of every subscription.
    Step(Vec<SubscriptionResponse>),
    /// A new subscription's first results.
    Subscription(SubscriptionResponse),
    /// `getVersion`'s answer.
    Version {
        /// TraCI API level, e.g. 20 for SUMO 1.15.
        api: i32,
        /// SUMO's identifier, e.g. `"SUMO 1.15.0"`.
        identifier: String,
    },
}

/// SUMO refused a command: the connection stays usable.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Refusal {
    /// `RTYPE_ERR` or `RTYPE_NOTIMPLEMENTED`, or 0 when SUMO skipped it after an earlier failure.
    pub result: u8,
    /// SUMO's error message.
    pub message: String,
}

/// The variables SUMO reported for one object: each either a value or SUMO's error text.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct VarResults(pub Vec<(u8, Result<Value, String>)>);

impl VarResults {
    /// The raw result for `var`, if it was subscribed.
    pub fn raw(&self, var: u8) -> Option<&Result<Value, String>> {
        self.0.iter().find(|(v, _)| *v == var).map(|(_, r)| r)
    }

    /// `var` converted to `T`; `None` when absent or when SUMO reported an error for it.
    pub fn get<T: FromValue>(&self, var: u8) -> Option<Result<T, TypeMismatch>> {
        match self.raw(var)? {
            Ok(v) => Some(T::from_value(v.clone())),
            Err(_) => None,
        }
    }
}

/// One subscription's results, delivered with each step.
#[derive(Debug, Clone, PartialEq)]
pub struct SubscriptionResponse {
    /// `RESPONSE_SUBSCRIBE_*` code: the domain and whether this is a context subscription.
    pub response: u8,
    /// The subscribed object (the context's centre for context subscriptions).
    pub object_id: String,
    /// The reported variables, of the object itself or of each object around it.
    pub data: SubscriptionData,
}

/// What one subscription reported in a step.
#[derive(Debug, Clone, PartialEq)]
pub enum SubscriptionData {
    /// A variable subscription: the object's own variables.
    Variables(VarResults),
    /// Objects of `domain` (a `CMD_GET_*_VARIABLE` code) around the centre, with their variables.
    Context {
        /// The context's domain (a `CMD_GET_*_VARIABLE` code).
        domain: u8,
        /// Each object in range, by ID, with its variables.
        objects: Vec<(String, VarResults)>,
    },
}

impl SubscriptionResponse {
    /// The object's variables, for a variable subscription; `None` for a context subscription.
    pub fn variables(&self) -> Option<&VarResults> {
        match &self.data {
            SubscriptionData::Variables(v) => Some(v),
            SubscriptionData::Context { .. } => None,
        }
    }

    /// The objects in range with their variables, for a context subscription; `None` otherwise.
    pub fn context_objects(&self) -> Option<&[(String, VarResults)]> {
        match &self.data {
            SubscriptionData::Context { objects, .. } => Some(objects),
            SubscriptionData::Variables(_) => None,
        }
    }
}

/// Variable-subscription response codes (the rest are context responses), as SUMO's Python client tells them apart.
pub fn is_variable_subscription(response: u8) -> bool {
    (c::RESPONSE_SUBSCRIBE_INDUCTIONLOOP_VARIABLE..=c::RESPONSE_SUBSCRIBE_BUSSTOP_VARIABLE).contains(&response)
        || (c::RESPONSE_SUBSCRIBE_PARKINGAREA_VARIABLE..=c::RESPONSE_SUBSCRIBE_OVERHEADWIRE_VARIABLE)
            .contains(&response)
}

fn var_results(r: &mut Reader<'_>, n: usize) -> Result<VarResults, DecodeError> {
    let mut out = Vec::with_capacity(n.min(r.remaining() / 2));
    for _ in 0..n {
        let var = r.u8()?;
        let status = r.u8()?;
        let value = Value::decode(r)?;
        out.push((var, if status == c::RTYPE_OK { Ok(value) } else { Err(error_text(value)) }));
    }
    Ok(VarResults(out))
}

fn error_text(v: Value) -> String {
    match v {
        Value::String(s) => s,
        other => format!("{other:?}"),
    }
}

/// What a step's answer carries: the number of subscription responses, then each one.
pub fn decode_step_results(r: &mut Reader<'_>) -> Result<Vec<SubscriptionResponse>, DecodeError> {
    let n = r.count(2)?;
    (0..n).map(|_| decode_subscription(r)).collect()
}

/// One subscription response command.
pub fn decode_subscription(r: &mut Reader<'_>) -> Result<SubscriptionResponse, DecodeError> {
    let (response, mut body) = r.command()?;
    let object_id = body.string()?;
    let data = if is_variable_subscription(response) {
        let n = usize::from(body.u8()?);
        SubscriptionData::Variables(var_results(&mut body, n)?)
    } else {
        let domain = body.u8()?;
        let n_vars = usize::from(body.u8()?);
        let n_objects = body.count(4)?;
        let mut objects = Vec::with_capacity(n_objects);
        for _ in 0..n_objects {
            let id = body.string()?;
            objects.push((id, var_results(&mut body, n_vars)?));
        }
        SubscriptionData::Context { domain, objects }
    };
    expect_consumed(&body, "subscription response")?;
    Ok(SubscriptionResponse { response, object_id, data })
}

fn expect_consumed(r: &Reader<'_>, what: &str) -> Result<(), DecodeError> {
    match r.remaining() {
        0 => Ok(()),
        n => Err(DecodeError::Unexpected(format!("{n} unread bytes after {what}"))),
    }
}

fn mismatch(what: &str, want: impl std::fmt::Debug, got: impl std::fmt::Debug) -> DecodeError {
    DecodeError::Unexpected(format!("{what}: expected {want:?}, got {got:?}"))
}

fn decode_payload(r: &mut Reader<'_>, expect: &Expect) -> Result<Reply, DecodeError> {
    Ok(match expect {
        Expect::Status => Reply::Ok,
        Expect::Get { response, var, object } => {
            let (id, mut body) = r.command()?;
            let (got_var, got_object) = (body.u8()?, body.string()?);
            if id != *response || got_var != *var || got_object != *object {
                return Err(mismatch("get response", (response, var, object), (id, got_var, got_object)));
            }
            let mut value = Value::decode(&mut body)?;
            // SUMO 1.15 announces `1 + 4n` items for getCollisions but sends `1 + 9n`: a compound
            // answer owns every byte of its response command, whatever its count says.
            if let Value::Compound(items) = &mut value {
                while !body.is_empty() {
                    items.push(Value::decode(&mut body)?);
                }
            }
            expect_consumed(&body, "get response")?;
            Reply::Value(value)
        }
        Expect::Step => Reply::Step(decode_step_results(r)?),
        Expect::Subscribe { response, object } => {
            let sub = decode_subscription(r)?;
            if sub.response != *response || sub.object_id != *object {
                return Err(mismatch("subscription response", (response, object), (sub.response, &sub.object_id)));
            }
            Reply::Subscription(sub)
        }
        Expect::Version => {
            let (id, mut body) = r.command()?;
            if id != c::CMD_GETVERSION {
                return Err(mismatch("version response", c::CMD_GETVERSION, id));
            }
            let reply = Reply::Version { api: body.i32()?, identifier: body.string()? };
            expect_consumed(&body, "version response")?;
            reply
        }
    })
}

/// The order in which SUMO answers a message's commands: SUMO runs the commands after a step once the
/// step is simulated, but writes the step's own answer last. (With two steps in one message SUMO 1.15
/// answers only one of them, so a pipeline holds at most one.)
pub fn answer_order(commands: &[(u8, Expect)]) -> impl Iterator<Item = usize> + '_ {
    let is_step = |i: &usize| commands[*i].1 == Expect::Step;
    (0..commands.len()).filter(move |i| !is_step(i)).chain((0..commands.len()).filter(is_step))
}

/// Decodes a whole reply message for commands sent in the order `commands` (their ids and expectations);
/// the results come back in that order.
///
/// The outer `Err` is a protocol violation (the stream can no longer be trusted); an inner `Err` is SUMO
/// refusing that one command. Should SUMO leave commands after a refusal unanswered, they are reported
/// as skipped.
pub fn decode_reply(body: &[u8], commands: &[(u8, Expect)]) -> Result<Vec<Result<Reply, Refusal>>, DecodeError> {
    let mut r = Reader::new(body);
    let mut out: Vec<Option<Result<Reply, Refusal>>> = vec![None; commands.len()];
    let mut failed = false;
    for index in answer_order(commands) {
        let (cmd, expect) = &commands[index];
        let out = &mut out[index];
        if failed && r.is_empty() {
            *out = Some(Err(Refusal {
                result: 0,
                message: "not executed: an earlier command in the message failed".into(),
            }));
            continue;
        }
        let (id, mut status) = r.command()?;
        let (result, message) = (status.u8()?, status.string()?);
        expect_consumed(&status, "status response")?;
        if id != *cmd {
            return Err(mismatch("status response", cmd, id));
        }
        if result == c::RTYPE_OK {
            *out = Some(Ok(decode_payload(&mut r, expect)?));
        } else if result == c::RTYPE_ERR || result == c::RTYPE_NOTIMPLEMENTED {
            failed = true;
            *out = Some(Err(Refusal { result, message }));
        } else {
            return Err(DecodeError::Unexpected(format!("unknown status 0x{result:02x} for command 0x{cmd:02x}")));
        }
    }
    expect_consumed(&r, "reply")?;
    Ok(out.into_iter().map(|o| o.expect("every command decoded")).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::traci::codec::Writer;

    fn status(w: &mut Writer, cmd: u8, result: u8, msg: &str) {
        let mut s = Writer::new();
        s.u8(result).string(msg);
        w.command(cmd, s.as_bytes());
    }

    #[test]
    fn get_reply_decodes_value() {
        let mut w = Writer::new();
        status(&mut w, c::CMD_GET_VEHICLE_VARIABLE, c::RTYPE_OK, "");
        let mut g = Writer::new();
        g.u8(c::VAR_SPEED).string("ego");
        Value::Double(13.5).encode(&mut g);
        w.command(c::RESPONSE_GET_VEHICLE_VARIABLE, g.as_bytes());
        let expect =
            Expect::Get { response: c::RESPONSE_GET_VEHICLE_VARIABLE, var: c::VAR_SPEED, object: "ego".into() };
        let out = decode_reply(w.as_bytes(), &[(c::CMD_GET_VEHICLE_VARIABLE, expect)]).unwrap();
        assert_eq!(out, vec![Ok(Reply::Value(Value::Double(13.5)))]);
    }

    #[test]
    fn refusal_keeps_sumo_message_and_skips_the_rest() {
        let mut w = Writer::new();
        status(&mut w, c::CMD_GET_VEHICLE_VARIABLE, c::RTYPE_ERR, "Vehicle 'x' is not known.");
        let get = Expect::Get { response: c::RESPONSE_GET_VEHICLE_VARIABLE, var: c::VAR_SPEED, object: "x".into() };
        let cmds = [(c::CMD_GET_VEHICLE_VARIABLE, get), (c::CMD_SIMSTEP, Expect::Step)];
        let out = decode_reply(w.as_bytes(), &cmds).unwrap();
        assert_eq!(out[0].as_ref().unwrap_err().message, "Vehicle 'x' is not known.");
        assert_eq!(out[1].as_ref().unwrap_err().result, 0);
    }

    #[test]
    fn context_subscription_in_step_reply() {
        let mut sub = Writer::new();
        sub.string("ego").u8(c::CMD_GET_VEHICLE_VARIABLE).u8(1).i32(2);
        for (id, speed) in [("a", 1.0), ("b", 2.0)] {
            sub.string(id).u8(c::VAR_SPEED).u8(c::RTYPE_OK);
            Value::Double(speed).encode(&mut sub);
        }
        let mut w = Writer::new();
        status(&mut w, c::CMD_SIMSTEP, c::RTYPE_OK, "");
        w.i32(1).command(c::RESPONSE_SUBSCRIBE_VEHICLE_CONTEXT, sub.as_bytes());
        let out = decode_reply(w.as_bytes(), &[(c::CMD_SIMSTEP, Expect::Step)]).unwrap();
        let Ok(Reply::Step(subs)) = &out[0] else { panic!("{out:?}") };
        let objects = subs[0].context_objects().unwrap();
        assert_eq!(objects.len(), 2);
        assert_eq!(objects[1].1.get::<f64>(c::VAR_SPEED), Some(Ok(2.0)));
    }

    #[test]
    fn step_answer_comes_last_whatever_its_position() {
        // Recorded from SUMO 1.15 for [step, get time]: the get's answer (time 0.1) precedes the step's.
        let reply = [
            0x07, 0xab, 0, 0, 0, 0, 0, 0x10, 0xbb, 0x66, 0, 0, 0, 0, 0x0b, 0x3f, 0xb9, 0x99, 0x99, 0x99, 0x99, 0x99,
            0x9a, 0x07, 0x02, 0, 0, 0, 0, 0, 0, 0, 0, 0,
        ];
        let get = Expect::Get { response: c::RESPONSE_GET_SIM_VARIABLE, var: c::VAR_TIME, object: String::new() };
        let cmds = [(c::CMD_SIMSTEP, Expect::Step), (c::CMD_GET_SIM_VARIABLE, get)];
        let out = decode_reply(&reply, &cmds).unwrap();
        assert_eq!(out, vec![Ok(Reply::Step(vec![])), Ok(Reply::Value(Value::Double(0.1)))]);
    }

    #[test]
    fn answer_for_another_command_is_a_protocol_error() {
        let mut w = Writer::new();
        status(&mut w, c::CMD_SIMSTEP, c::RTYPE_OK, "");
        assert!(decode_reply(w.as_bytes(), &[(c::CMD_LOAD, Expect::Status)]).is_err());
    }
}
