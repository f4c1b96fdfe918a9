//! One module per TraCI domain. Each is nearly declarative: one line per typed getter or setter, with
//! units in the doc. Functions build requests; send them with `Client::exec` or batch them in a
//! `Pipeline`.

pub mod edge;
pub mod filter;
pub mod junction;
pub mod lane;
pub mod person;
pub mod route;
pub mod simulation;
pub mod vehicle;
pub mod vehicletype;

/// Getters of one object: `name(id) -> Get<T>`; also lists them in `GETTERS` for the uniqueness test.
macro_rules! getters {
    ($domain:literal, $cmd:expr; $( $(#[$doc:meta])* $name:ident : $var:ident => $ty:ty; )*) => {
        $( $(#[$doc])*
        pub fn $name(id: impl Into<String>) -> $crate::traci::request::Get<$ty> {
            $crate::traci::request::Get::new(concat!($domain, ".", stringify!($name)), $cmd, $crate::traci::constants::$var, id)
        } )*
        /// `(getter, variable code)` of every getter above.
        pub const GETTERS: &[(&str, u8)] = &[$((stringify!($name), $crate::traci::constants::$var)),*];
    };
}

/// Getters of a whole domain (no object id): `name() -> Get<T>`.
macro_rules! global_getters {
    ($domain:literal, $cmd:expr; $( $(#[$doc:meta])* $name:ident : $var:ident => $ty:ty; )*) => {
        $( $(#[$doc])*
        pub fn $name() -> $crate::traci::request::Get<$ty> {
            $crate::traci::request::Get::new(concat!($domain, ".", stringify!($name)), $cmd, $crate::traci::constants::$var, "")
        } )*
        /// `(getter, variable code)` of every domain-wide getter above.
        pub const GLOBAL_GETTERS: &[(&str, u8)] = &[$((stringify!($name), $crate::traci::constants::$var)),*];
    };
}

/// Setters taking one plain value: `name(id, value) -> Set`.
macro_rules! setters {
    ($domain:literal, $cmd:expr; $( $(#[$doc:meta])* $name:ident : $var:ident => $variant:ident($ty:ty); )*) => {
        $( $(#[$doc])*
        pub fn $name(id: impl Into<String>, value: impl Into<$ty>) -> $crate::traci::request::Set {
            $crate::traci::request::Set::new(concat!($domain, ".", stringify!($name)), $cmd,
                $crate::traci::constants::$var, id, $crate::traci::value::Value::$variant(value.into()))
        } )*
        /// `(setter, variable code)` of every one-value setter above.
        pub const SETTERS: &[(&str, u8)] = &[$((stringify!($name), $crate::traci::constants::$var)),*];
    };
}

/// `subscribe(id, vars)` and `subscribe_context(id, domain, range, vars)` for a domain.
macro_rules! subscriptions {
    ($domain:literal, $var_cmd:expr, $ctx_cmd:expr) => {
        /// Subscribes to variables of `id`; results arrive with every step (empty `vars` unsubscribes).
        pub fn subscribe(id: impl Into<String>, vars: &[u8]) -> $crate::traci::request::Subscribe {
            use $crate::traci::request::{Subscribe, SubscriptionKind};
            Subscribe::new(concat!($domain, ".subscribe"), $var_cmd, id, SubscriptionKind::Variables, vars)
        }

        /// Subscribes to `vars` of every object of `domain` (a `CMD_GET_*_VARIABLE` code, e.g.
        /// `CMD_GET_VEHICLE_VARIABLE`) within `range` metres of `id`; narrow it with a filter sent right after.
        pub fn subscribe_context(
            id: impl Into<String>,
            domain: u8,
            range: f64,
            vars: &[u8],
        ) -> $crate::traci::request::Subscribe {
            use $crate::traci::request::{Subscribe, SubscriptionKind};
            let kind = SubscriptionKind::Context { domain, range };
            Subscribe::new(concat!($domain, ".subscribe_context"), $ctx_cmd, id, kind, vars)
        }
    };
}

pub(crate) use {getters, global_getters, setters, subscriptions};

#[cfg(test)]
mod tests {
    use std::collections::HashMap;

    fn assert_unique(domain: &str, table: &[(&str, u8)]) {
        let mut seen: HashMap<u8, &str> = HashMap::new();
        for (name, code) in table {
            if let Some(prev) = seen.insert(*code, name) {
                panic!("{domain}: {name} and {prev} both use variable 0x{code:02x}");
            }
        }
    }

    #[test]
    fn no_code_is_defined_twice_within_a_domain() {
        let tables: &[(&str, &[(&str, u8)])] = &[
            ("simulation getters", super::simulation::GLOBAL_GETTERS),
            ("vehicle getters", super::vehicle::GETTERS),
            ("vehicle global getters", super::vehicle::GLOBAL_GETTERS),
            ("vehicle setters", super::vehicle::SETTERS),
            ("vehicletype getters", super::vehicletype::GETTERS),
            ("vehicletype setters", super::vehicletype::SETTERS),
            ("route getters", super::route::GETTERS),
            ("lane getters", super::lane::GETTERS),
            ("lane setters", super::lane::SETTERS),
            ("edge getters", super::edge::GETTERS),
            ("edge setters", super::edge::SETTERS),
            ("junction getters", super::junction::GETTERS),
            ("person getters", super::person::GETTERS),
        ];
        for (domain, table) in tables {
            assert!(!table.is_empty(), "{domain} is empty");
            assert_unique(domain, table);
        }
    }

    #[test]
    fn uniqueness_check_catches_a_duplicate() {
        let dup = [("speed", 0x40), ("lateral_speed", 0x40)];
        assert!(std::panic::catch_unwind(|| assert_unique("x", &dup)).is_err());
    }
}
