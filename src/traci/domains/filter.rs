//! Context-subscription filters (SUMO 1.15): sent right after a vehicle context subscription, they
//! narrow the vehicles it returns. Several filters combine.

use crate::traci::codec::Writer;
use crate::traci::constants as c;
use crate::traci::request::Control;
use crate::traci::value::Value;

/// One context-subscription filter (SUMO's `addSubscriptionFilter*`), applied to the vehicles around the ego.
#[derive(Debug, Clone, PartialEq)]
pub enum Filter {
    /// Only vehicles on these lanes relative to the ego's (0 = ego lane, -1 right, +1 left).
    Lanes(Vec<i8>),
    /// Drop vehicles on opposite-direction lanes (SUMO ignores it unless a lanes filter is also set).
    NoOpposite,
    /// Only vehicles up to this distance ahead along the road network, m.
    DownstreamDistance(f64),
    /// Only vehicles up to this distance behind along the road network, m.
    UpstreamDistance(f64),
    /// Only the leader and follower on each of these relative lanes. SUMO requires a lanes filter
    /// with it (it aborts otherwise), so this sends both.
    LeadFollow(Vec<i8>),
    /// Only foes on conflicting junction links ahead, within this distance to the junction, m.
    Turn(f64),
    /// Only these vehicle classes.
    VClass(Vec<String>),
    /// Only these vehicle types.
    VType(Vec<String>),
    /// Only vehicles within this opening angle around the ego's heading, degrees.
    FieldOfVision(f64),
    /// Only vehicles within this lateral distance of the ego's route, m.
    LateralDistance(f64),
}

/// The filter commands for the most recent context subscription (one, or two for `LeadFollow`).
pub fn add_filter(filter: Filter) -> Vec<Control> {
    match filter {
        Filter::LeadFollow(lanes) => vec![command(&Filter::LeadFollow(Vec::new())), command(&Filter::Lanes(lanes))],
        other => vec![command(&other)],
    }
}

fn command(filter: &Filter) -> Control {
    let mut w = Writer::new();
    match filter {
        Filter::Lanes(lanes) => {
            w.u8(c::FILTER_TYPE_LANES).u8(u8::try_from(lanes.len()).expect("at most 255 lanes"));
            for l in lanes {
                w.i8(*l);
            }
        }
        Filter::NoOpposite => {
            w.u8(c::FILTER_TYPE_NOOPPOSITE);
        }
        Filter::LeadFollow(_) => {
            w.u8(c::FILTER_TYPE_LEAD_FOLLOW);
        }
        Filter::DownstreamDistance(d) => typed(&mut w, c::FILTER_TYPE_DOWNSTREAM_DIST, Value::Double(*d)),
        Filter::UpstreamDistance(d) => typed(&mut w, c::FILTER_TYPE_UPSTREAM_DIST, Value::Double(*d)),
        Filter::Turn(d) => typed(&mut w, c::FILTER_TYPE_TURN, Value::Double(*d)),
        Filter::FieldOfVision(a) => typed(&mut w, c::FILTER_TYPE_FIELD_OF_VISION, Value::Double(*a)),
        Filter::LateralDistance(d) => typed(&mut w, c::FILTER_TYPE_LATERAL_DIST, Value::Double(*d)),
        Filter::VClass(v) => typed(&mut w, c::FILTER_TYPE_VCLASS, Value::StringList(v.clone())),
        Filter::VType(v) => typed(&mut w, c::FILTER_TYPE_VTYPE, Value::StringList(v.clone())),
    }
    Control {
        name: "vehicle.add_subscription_filter",
        command: c::CMD_ADD_SUBSCRIPTION_FILTER,
        content: w.into_bytes(),
    }
}

fn typed(w: &mut Writer, filter: u8, v: Value) {
    w.u8(filter);
    v.encode(w);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn filter_encodings_match_sumos_python_client() {
        assert_eq!(add_filter(Filter::NoOpposite)[0].content, [c::FILTER_TYPE_NOOPPOSITE]);
        assert_eq!(add_filter(Filter::Lanes(vec![0, -1]))[0].content, [c::FILTER_TYPE_LANES, 2, 0, 0xff]);
        let lf = add_filter(Filter::LeadFollow(vec![0]));
        assert_eq!(
            (lf[0].content.as_slice(), lf[1].content.as_slice()),
            (&[c::FILTER_TYPE_LEAD_FOLLOW][..], &[c::FILTER_TYPE_LANES, 1, 0][..])
        );
        let d = add_filter(Filter::DownstreamDistance(1.0))[0].content.clone();
        assert_eq!(d, [c::FILTER_TYPE_DOWNSTREAM_DIST, c::TYPE_DOUBLE, 0x3f, 0xf0, 0, 0, 0, 0, 0, 0]);
    }
}
