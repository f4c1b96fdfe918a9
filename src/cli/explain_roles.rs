//! Where a model's attention goes, by who the neighbours are to the ego: its leader, others on its
//! path, the foes it must yield to at a conflict area, those that must yield to it, the rest. The
//! roles come from the map features (`obs::map_features`, what FSM-TTC decides from), computed
//! here from each decision's scene whatever features the model itself sees, so a paper-features
//! model and a map-features one are summarised alike.

use dqgat::agent::explain::GraphWeights;
use dqgat::obs::map_features::{MapFeatures, MAP_NAMES};
use dqgat::obs::{ConflictMap, Observation, VehicleState};
use dqgat::scenario::Scenario;
use serde::Serialize;
use std::collections::BTreeMap;
use std::sync::Arc;

/// Who a graph node is to the ego.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Role {
    /// The ego's own node.
    Ego,
    /// The nearest vehicle whose footprint is in the ego's swept path ahead.
    Leader,
    /// Another vehicle in the ego's path ahead.
    OnPath,
    /// On a foe path through a conflict area ahead where the ego must yield.
    EgoYields,
    /// On a foe path through a conflict area ahead where it must yield to the ego.
    FoeYields,
    /// Anyone else in the graph.
    Other,
}

impl Role {
    /// Every role, in table order.
    pub const ALL: [Role; 6] = [Role::Ego, Role::Leader, Role::OnPath, Role::EgoYields, Role::FoeYields, Role::Other];

    /// As the JSON and the summary line spell it.
    pub fn name(self) -> &'static str {
        match self {
            Role::Ego => "ego",
            Role::Leader => "leader",
            Role::OnPath => "on-path",
            Role::EgoYields => "ego-yields",
            Role::FoeYields => "foe-yields",
            Role::Other => "other",
        }
    }

    /// From a neighbour's map-feature row (`MAP_NAMES` order): leader first, then on the path,
    /// then a matched conflict by who yields.
    fn of(row: &[f64]) -> Role {
        let set = |name: &str| row[MAP_NAMES.iter().position(|n| *n == name).expect("a map-feature column")] > 0.5;
        match (set("on_path"), set("leader"), set("matched"), set("ego_yields")) {
            (_, true, _, _) => Role::Leader,
            (true, _, _, _) => Role::OnPath,
            (_, _, true, true) => Role::EgoYields,
            (_, _, true, false) => Role::FoeYields,
            _ => Role::Other,
        }
    }
}

/// The roles of one scenario's graph nodes, decision after decision.
pub struct RoleReader {
    features: MapFeatures,
}

impl RoleReader {
    /// Against `scenario`'s conflict map; one per episode.
    pub fn new(scenario: &Scenario) -> Self {
        Self { features: MapFeatures::new(Arc::new(ConflictMap::new(scenario))) }
    }

    /// The role of every node of `obs.graph`, in slot order (the ego first).
    pub fn roles(&mut self, obs: &Observation) -> Vec<Role> {
        let others: Vec<&VehicleState> =
            obs.graph.ids[1..].iter().filter_map(|id| obs.scene.others.iter().find(|v| &v.id == id)).collect();
        let rows = self.features.rows(&obs.scene, &others);
        std::iter::once(Role::Ego).chain(rows[1..].iter().map(|r| Role::of(r))).collect()
    }
}

/// One role's share of the ego's attention in one layer, over an episode's decisions.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RoleShare {
    /// Mean over decisions of the attention (heads averaged) on the nodes of this role.
    pub attention: f64,
    /// Mean number of nodes of this role per decision.
    pub nodes: f64,
    /// Decisions with at least one node of this role.
    pub decisions: usize,
}

/// Per layer (`layer1`, `layer2`), per role: what the ego attended to over the episode.
pub type AttentionByRole = BTreeMap<String, BTreeMap<&'static str, RoleShare>>;

/// Sums each decision's head-averaged attention by role and averages over decisions; None
/// without attention (a GCN's fixed adjacency or DenseBEV).
pub fn summarise(decisions: &[(Vec<Role>, Option<&GraphWeights>)]) -> Option<AttentionByRole> {
    let rows: Vec<(&Vec<Role>, Vec<Vec<f32>>)> = decisions
        .iter()
        .filter_map(|(roles, g)| match g {
            Some(w @ GraphWeights::Gat { .. }) => Some((roles, w.head_means())),
            _ => None,
        })
        .collect();
    if rows.is_empty() {
        return None;
    }
    let mut out = AttentionByRole::new();
    for layer in 0..2 {
        let mut table = BTreeMap::new();
        for role in Role::ALL {
            let (mut attention, mut nodes, mut seen) = (0.0, 0.0, 0);
            for (roles, means) in &rows {
                let picked: Vec<usize> = (0..roles.len()).filter(|&k| roles[k] == role).collect();
                attention +=
                    picked.iter().map(|&k| f64::from(means[layer].get(k).copied().unwrap_or(0.0))).sum::<f64>();
                nodes += picked.len() as f64;
                seen += usize::from(!picked.is_empty());
            }
            let n = rows.len() as f64;
            table.insert(role.name(), RoleShare { attention: attention / n, nodes: nodes / n, decisions: seen });
        }
        out.insert(format!("layer{}", layer + 1), table);
    }
    Some(out)
}

/// One line per layer: each role's attention share and its mean node count.
pub fn describe(summary: &AttentionByRole, decisions: usize) -> String {
    summary
        .iter()
        .map(|(layer, table)| {
            let parts: Vec<String> = Role::ALL
                .iter()
                .filter_map(|r| table.get(r.name()).map(|s| (r, s)))
                .filter(|(_, s)| s.decisions > 0)
                .map(|(r, s)| {
                    format!("{} {:.2} ({:.1} nodes, in {} of {decisions})", r.name(), s.attention, s.nodes, s.decisions)
                })
                .collect();
            format!("{layer} attention of the ego, heads averaged: {}", parts.join("; "))
        })
        .collect::<Vec<_>>()
        .join("\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roles_come_from_the_map_feature_row_leader_first() {
        let row = |on_path: f64, leader: f64, matched: f64, ego_yields: f64| {
            let mut r = [0.0; 13];
            (r[0], r[1], r[3], r[7]) = (on_path, leader, matched, ego_yields);
            r
        };
        assert_eq!(Role::of(&row(1.0, 1.0, 1.0, 1.0)), Role::Leader);
        assert_eq!(Role::of(&row(1.0, 0.0, 1.0, 1.0)), Role::OnPath);
        assert_eq!(Role::of(&row(0.0, 0.0, 1.0, 1.0)), Role::EgoYields);
        assert_eq!(Role::of(&row(0.0, 0.0, 1.0, 0.0)), Role::FoeYields);
        assert_eq!(Role::of(&row(0.0, 0.0, 0.0, 0.0)), Role::Other);
    }

    #[test]
    fn attention_is_summed_by_role_and_averaged_over_decisions() {
        let gat = |w: Vec<f32>| GraphWeights::Gat { layer1: vec![w.clone(), w.clone()], layer2: vec![w.clone(), w] };
        let (a, b) = (gat(vec![0.5, 0.3, 0.2, 0.0]), gat(vec![0.2, 0.0, 0.8, 0.0]));
        let roles_a = vec![Role::Ego, Role::Leader, Role::Other];
        let roles_b = vec![Role::Ego, Role::Other, Role::Other];
        let s = summarise(&[(roles_a, Some(&a)), (roles_b, Some(&b))]).unwrap();
        let l2 = &s["layer2"];
        assert!((l2["leader"].attention - 0.15).abs() < 1e-6 && l2["leader"].decisions == 1);
        assert!((l2["other"].attention - 0.5).abs() < 1e-6 && (l2["other"].nodes - 1.5).abs() < 1e-9);
        assert!((l2["ego"].attention - 0.35).abs() < 1e-6);
        assert!(describe(&s, 2).contains("leader 0.15 (0.5 nodes, in 1 of 2)"), "{}", describe(&s, 2));
        assert!(summarise(&[(vec![Role::Ego], Some(&GraphWeights::Gcn { adjacency: vec![1.0] }))]).is_none());
    }
}
