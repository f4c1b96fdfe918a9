//! Random and mutated replies never make the decoder panic, and what it allocates is bounded by
//! the bytes actually received (a counting allocator measures the peak), whatever the length fields say.

use dqgat::traci::codec::{Reader, Writer};
use dqgat::traci::constants as c;
use dqgat::traci::response::{decode_reply, decode_subscription, Expect};
use dqgat::traci::Value;
use proptest::prelude::*;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static LIVE: Cell<usize> = const { Cell::new(0) };
    static PEAK: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = LIVE.try_with(|l| {
            l.set(l.get() + layout.size());
            let _ = PEAK.try_with(|p| p.set(p.get().max(l.get())));
        });
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        let _ = LIVE.try_with(|l| l.set(l.get().saturating_sub(layout.size())));
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// Peak bytes allocated on this thread while running `f`.
fn peak_during(f: impl FnOnce()) -> usize {
    let base = LIVE.with(|l| l.get());
    PEAK.with(|p| p.set(base));
    f();
    PEAK.with(|p| p.get()) - base
}

fn expectations() -> Vec<(u8, Expect)> {
    let get = Expect::Get { response: c::RESPONSE_GET_VEHICLE_VARIABLE, var: c::VAR_SPEED, object: "ego".into() };
    let sub = Expect::Subscribe { response: c::RESPONSE_SUBSCRIBE_VEHICLE_CONTEXT, object: "ego".into() };
    vec![
        (c::CMD_GET_VEHICLE_VARIABLE, get),
        (c::CMD_SIMSTEP, Expect::Step),
        (c::CMD_SUBSCRIBE_VEHICLE_CONTEXT, sub),
        (c::CMD_GETVERSION, Expect::Version),
        (c::CMD_SET_VEHICLE_VARIABLE, Expect::Status),
    ]
}

/// A well-formed reply for `expectations()`: the material the mutations start from.
fn valid_reply() -> Vec<u8> {
    let mut w = Writer::new();
    let status = |w: &mut Writer, cmd: u8| {
        let mut s = Writer::new();
        s.u8(c::RTYPE_OK).string("");
        w.command(cmd, s.as_bytes());
    };
    status(&mut w, c::CMD_GET_VEHICLE_VARIABLE);
    let mut g = Writer::new();
    g.u8(c::VAR_SPEED).string("ego");
    Value::Compound(vec![Value::Int(1), Value::StringList(vec!["a".into(), "b".into()])]).encode(&mut g);
    w.command(c::RESPONSE_GET_VEHICLE_VARIABLE, g.as_bytes());
    let mut ctx = Writer::new();
    ctx.string("ego").u8(c::CMD_GET_VEHICLE_VARIABLE).u8(2).i32(3);
    for i in 0..3 {
        ctx.string(&format!("v{i}")).u8(c::VAR_POSITION).u8(c::RTYPE_OK);
        Value::Pos2D(dqgat::traci::Position2D { x: i as f64, y: 1.0 }).encode(&mut ctx);
        ctx.u8(c::VAR_SHAPE).u8(c::RTYPE_OK);
        Value::Polygon(vec![Default::default(); 3]).encode(&mut ctx);
    }
    status(&mut w, c::CMD_SUBSCRIBE_VEHICLE_CONTEXT);
    w.command(c::RESPONSE_SUBSCRIBE_VEHICLE_CONTEXT, ctx.as_bytes());
    status(&mut w, c::CMD_GETVERSION);
    let mut v = Writer::new();
    v.i32(20).string("SUMO 1.15.0");
    w.command(c::CMD_GETVERSION, v.as_bytes());
    status(&mut w, c::CMD_SET_VEHICLE_VARIABLE);
    status(&mut w, c::CMD_SIMSTEP);
    w.i32(1).command(c::RESPONSE_SUBSCRIBE_VEHICLE_CONTEXT, ctx.as_bytes());
    w.into_bytes()
}

fn decode_everything(bytes: &[u8]) {
    let _ = decode_reply(bytes, &expectations());
    let _ = Value::decode(&mut Reader::new(bytes));
    let _ = decode_subscription(&mut Reader::new(bytes));
    let _ = Reader::new(bytes).command();
}

/// Decoded structures may be a few dozen times larger than their wire form, never more.
fn allocation_bound(input: usize) -> usize {
    64 * input + 4096
}

#[test]
fn the_valid_reply_decodes() {
    let out = decode_reply(&valid_reply(), &expectations()).unwrap();
    assert!(out.iter().all(|r| r.is_ok()), "{out:?}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(3000))]

    #[test]
    fn random_bytes_never_panic_and_allocate_little(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        let peak = peak_during(|| decode_everything(&bytes));
        prop_assert!(peak <= allocation_bound(bytes.len()), "peak {} for {} bytes", peak, bytes.len());
    }

    #[test]
    fn mutated_replies_never_panic_and_allocate_little(
        edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..8),
        cut in any::<prop::sample::Index>(),
        truncate in any::<bool>(),
    ) {
        let mut bytes = valid_reply();
        for (at, value) in edits {
            let i = at.index(bytes.len());
            bytes[i] = value;
        }
        if truncate {
            bytes.truncate(cut.index(bytes.len()));
        }
        let peak = peak_during(|| decode_everything(&bytes));
        prop_assert!(peak <= allocation_bound(bytes.len()), "peak {} for {} bytes", peak, bytes.len());
    }

    #[test]
    fn huge_length_fields_allocate_nothing_big(tag in prop::sample::select(vec![
        c::TYPE_STRING, c::TYPE_STRINGLIST, c::TYPE_COMPOUND, c::TYPE_DOUBLELIST, c::TYPE_POLYGON,
    ]), len in any::<i32>()) {
        let mut bytes = vec![tag];
        if tag == c::TYPE_POLYGON { bytes.push(0); }
        bytes.extend_from_slice(&len.to_be_bytes());
        bytes.extend_from_slice(&[0u8; 16]);
        let peak = peak_during(|| { let _ = Value::decode(&mut Reader::new(&bytes)); });
        prop_assert!(peak <= allocation_bound(bytes.len()));
    }
}

#[test]
fn the_counting_allocator_sees_allocations() {
    let peak = peak_during(|| {
        let v = vec![0u8; 100_000];
        std::hint::black_box(&v);
    });
    assert!(peak >= 100_000, "{peak}");
}
