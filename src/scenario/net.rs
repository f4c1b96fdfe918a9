//! The parts of a SUMO `.net.xml` that scenarios, traffic and drawings need: edges with their lanes
//! (centre-line shape, width, speed, length), junctions (type, outline) and lane-to-lane connections.
//! Parsed once per file with quick-xml; coordinates are SUMO's network coordinates in metres.

use super::ScenarioError;
use quick_xml::events::{BytesStart, Event};
use quick_xml::Reader;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// A point in network coordinates, m.
pub type Point = [f64; 2];

/// One lane of an edge (or of a junction interior) as the net file describes it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Lane {
    /// `<edge>_<index>`, e.g. `W2C_0`; internal lanes `:<junction>_<n>_<lane>`.
    pub id: String,
    /// Index on its edge (0 = rightmost).
    pub index: u32,
    /// Speed limit, m/s.
    pub speed: f64,
    /// Length along the centre line, m.
    pub length: f64,
    /// Width, m.
    pub width: f64,
    /// Centre line, m.
    pub shape: Vec<Point>,
    /// `allow` as written in the net (empty: every class not disallowed).
    pub allow: String,
    /// `disallow` as written in the net (vehicle classes that may not use the lane).
    pub disallow: String,
}

/// One edge of the net: a road from junction to junction, or a junction interior.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Edge {
    /// Edge ID, e.g. `W2C`; internal edges `:<junction>_<n>`.
    pub id: String,
    /// Empty for a normal edge; `internal` for junction interiors (ids start with ':').
    pub function: String,
    /// ID of the junction it starts at (empty for internal edges).
    pub from: String,
    /// ID of the junction it ends at (empty for internal edges).
    pub to: String,
    /// Road priority (-1 when the net has none): at a priority junction the higher one is the major road.
    pub priority: i32,
    /// Its lanes, rightmost first.
    pub lanes: Vec<Lane>,
}

impl Edge {
    /// Whether this is a junction interior (`function="internal"`).
    pub fn is_internal(&self) -> bool {
        self.function == "internal"
    }

    /// Length of the edge (its first lane), m.
    pub fn length(&self) -> f64 {
        self.lanes.first().map_or(0.0, |l| l.length)
    }
}

/// One junction (node) of the net.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Junction {
    /// Junction ID, e.g. `C`.
    pub id: String,
    /// SUMO junction type: `priority`, `dead_end`, `internal`, `allway_stop`, …
    pub kind: String,
    /// Its position (`x`, `y`), m.
    pub center: Point,
    /// Outline polygon, m (may be empty for dead ends).
    pub shape: Vec<Point>,
    /// Right-of-way logic: for link `i`, `foes[i][j]` says links `i` and `j` conflict and
    /// `response[i][j]` that `i` must yield to `j`.
    pub foes: Vec<Vec<bool>>,
    /// `response[i][j]`: link `i` must yield to link `j` (see `foes`).
    pub response: Vec<Vec<bool>>,
}

/// A lane-to-lane connection between two normal edges.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Connection {
    /// Edge the connection leaves.
    pub from: String,
    /// Edge it leads to.
    pub to: String,
    /// Lane index on `from`.
    pub from_lane: u32,
    /// Lane index on `to`.
    pub to_lane: u32,
    /// `s` straight, `l`/`r` left/right, `L`/`R` partial, `t` turnaround.
    pub dir: String,
    /// The internal lane driven inside the junction (empty for none).
    pub via: String,
}

/// A parsed SUMO net: edges, junctions and connections by ID. Serializable so that env workers
/// receive a scenario whole (its net included).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Net {
    /// The net file it was read from.
    pub file: PathBuf,
    /// Every edge by ID, internal edges included.
    pub edges: BTreeMap<String, Edge>,
    /// Every junction by ID.
    pub junctions: BTreeMap<String, Junction>,
    /// Every connection between two normal edges.
    pub connections: Vec<Connection>,
    /// Internal lane → the next internal lane of the same connection (junctions with an internal
    /// waiting position split a connection's interior into two lanes).
    pub internal_via: BTreeMap<String, String>,
    /// The junction whose `<request>` children are being read.
    #[serde(skip)]
    current_junction: Option<String>,
}

impl Net {
    /// Reads and parses a `.net.xml` file.
    pub fn load(path: &Path) -> Result<Net, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::io(path, e))?;
        Net::parse(&text, path)
    }

    /// Parses net XML; `path` only names the file in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Net, ScenarioError> {
        let mut net = Net { file: path.to_path_buf(), ..Net::default() };
        let mut reader = Reader::from_str(text);
        let mut edge: Option<Edge> = None;
        let bad = |m: String| ScenarioError::Xml { path: path.to_path_buf(), message: m };
        loop {
            let pos = reader.buffer_position();
            match reader.read_event() {
                Ok(Event::Start(e)) => match e.name().as_ref() {
                    b"edge" => edge = Some(parse_edge(&e).map_err(|m| bad(format!("{m} (byte {pos})")))?),
                    other => net.element(other, &e, edge.as_mut()).map_err(|m| bad(format!("{m} (byte {pos})")))?,
                },
                Ok(Event::Empty(e)) => match e.name().as_ref() {
                    b"edge" => net.add_edge(parse_edge(&e).map_err(|m| bad(format!("{m} (byte {pos})")))?),
                    other => net.element(other, &e, edge.as_mut()).map_err(|m| bad(format!("{m} (byte {pos})")))?,
                },
                Ok(Event::End(e)) if e.name().as_ref() == b"edge" => {
                    if let Some(done) = edge.take() {
                        net.add_edge(done);
                    }
                }
                Ok(Event::Eof) => break,
                Ok(_) => {}
                Err(e) => return Err(bad(format!("malformed XML at byte {pos}: {e}"))),
            }
        }
        if net.edges.is_empty() {
            return Err(bad("no <edge> elements: not a SUMO network".into()));
        }
        Ok(net)
    }

    fn add_edge(&mut self, edge: Edge) {
        self.edges.insert(edge.id.clone(), edge);
    }

    fn element(&mut self, name: &[u8], e: &BytesStart, edge: Option<&mut Edge>) -> Result<(), String> {
        match name {
            b"lane" => match edge {
                Some(edge) => edge.lanes.push(parse_lane(e)?),
                None => return Err("<lane> outside an <edge>".into()),
            },
            b"junction" => {
                let j = parse_junction(e)?;
                self.current_junction = Some(j.id.clone());
                self.junctions.insert(j.id.clone(), j);
            }
            b"request" => {
                let (index, response, foes) = parse_request(e)?;
                let id = self.current_junction.clone().ok_or("<request> outside a <junction>")?;
                let j = self.junctions.get_mut(&id).ok_or("<request> outside a <junction>")?;
                if j.foes.len() <= index {
                    j.foes.resize(index + 1, Vec::new());
                    j.response.resize(index + 1, Vec::new());
                }
                j.foes[index] = foes;
                j.response[index] = response;
            }
            b"connection" => {
                let c = parse_connection(e)?;
                if !c.from.starts_with(':') {
                    self.connections.push(c);
                } else if !c.via.is_empty() {
                    self.internal_via.insert(format!("{}_{}", c.from, c.from_lane), c.via);
                }
            }
            _ => {}
        }
        Ok(())
    }

    /// An edge by ID.
    pub fn edge(&self, id: &str) -> Option<&Edge> {
        self.edges.get(id)
    }

    /// Normal (non-internal) edges.
    pub fn normal_edges(&self) -> impl Iterator<Item = &Edge> {
        self.edges.values().filter(|e| !e.is_internal())
    }

    /// Whether some lane of `from` connects to some lane of `to`.
    pub fn connected(&self, from: &str, to: &str) -> bool {
        self.connections.iter().any(|c| c.from == from && c.to == to)
    }

    /// The link index of the connection `from` → `to` at the junction between them: SUMO names
    /// a connection's first internal lane `:<junction>_<link index>_<lane>`.
    pub fn link_index(&self, from: &str, to: &str) -> Option<usize> {
        let c = self.connections.iter().find(|c| c.from == from && c.to == to && !c.via.is_empty())?;
        let edge = c.via.rsplit_once('_')?.0;
        edge.rsplit_once('_')?.1.parse().ok()
    }

    /// Whether the movements `a` and `b` (each `(from, to)`) conflict at `junction`.
    pub fn movements_conflict(&self, junction: &str, a: (&str, &str), b: (&str, &str)) -> bool {
        let (Some(j), Some(i), Some(k)) =
            (self.junctions.get(junction), self.link_index(a.0, a.1), self.link_index(b.0, b.1))
        else {
            return false;
        };
        j.foes.get(i).and_then(|row| row.get(k)).copied().unwrap_or(false)
    }

    /// A lane by id (`<edge>_<index>`, internal lanes included).
    pub fn lane(&self, id: &str) -> Option<&Lane> {
        let (edge, _) = id.rsplit_once('_')?;
        self.edges.get(edge)?.lanes.iter().find(|l| l.id == id)
    }

    /// The connections from edge `from` to edge `to` that a vehicle drives through a junction
    /// interior (those with a `via` lane), in the net's order: the first is the lane a route takes
    /// unless it names another.
    pub fn driven_connections<'n>(&'n self, from: &'n str, to: &'n str) -> impl Iterator<Item = &'n Connection> + 'n {
        self.connections.iter().filter(move |c| c.from == from && c.to == to && !c.via.is_empty())
    }

    /// The internal lanes a connection drives from its `via` lane on (junctions with an internal
    /// waiting position split a connection's interior in two).
    pub fn via_chain(&self, via: &str) -> Vec<&Lane> {
        let mut out = Vec::new();
        let mut next = Some(via);
        while let Some(lane) = next.and_then(|id| self.lane(id)) {
            out.push(lane);
            next = self.internal_via.get(&lane.id).map(String::as_str);
            if out.len() > 8 {
                break; // a cycle would be a broken net; never loop forever
            }
        }
        out
    }

    /// Every internal lane of every connection from edge `from` to edge `to`.
    pub fn interior_lanes(&self, from: &str, to: &str) -> Vec<&Lane> {
        self.connections
            .iter()
            .filter(|c| c.from == from && c.to == to && !c.via.is_empty())
            .flat_map(|c| self.via_chain(&c.via))
            .collect()
    }

    /// Length driven inside a junction from internal lane `via` on, m.
    pub fn interior_length(&self, via: &str) -> f64 {
        self.via_chain(via).iter().map(|l| l.length).sum()
    }

    /// Edges that start at a dead end (where traffic enters the network).
    pub fn source_edges(&self) -> Vec<&Edge> {
        let dead_ends: BTreeSet<&str> =
            self.junctions.values().filter(|j| j.kind == "dead_end").map(|j| j.id.as_str()).collect();
        self.normal_edges().filter(|e| dead_ends.contains(e.from.as_str())).collect()
    }

    /// Axis-aligned bounds of every lane and junction shape: (min, max), m.
    pub fn bounds(&self) -> (Point, Point) {
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        let lanes = self.edges.values().flat_map(|e| e.lanes.iter()).flat_map(|l| l.shape.iter());
        for p in lanes.chain(self.junctions.values().flat_map(|j| j.shape.iter())) {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        (lo, hi)
    }
}

fn attrs(e: &BytesStart) -> Result<BTreeMap<String, String>, String> {
    let mut out = BTreeMap::new();
    for a in e.attributes() {
        let a = a.map_err(|err| format!("bad attribute in <{}>: {err}", String::from_utf8_lossy(e.name().as_ref())))?;
        let key = String::from_utf8_lossy(a.key.as_ref()).into_owned();
        let value = a.unescape_value().map_err(|err| format!("bad attribute value `{key}`: {err}"))?;
        out.insert(key, value.into_owned());
    }
    Ok(out)
}

fn required<'a>(a: &'a BTreeMap<String, String>, elem: &str, key: &str) -> Result<&'a str, String> {
    a.get(key).map(String::as_str).ok_or_else(|| format!("<{elem}> without `{key}`"))
}

fn number<T: std::str::FromStr>(a: &BTreeMap<String, String>, elem: &str, key: &str) -> Result<T, String> {
    let s = required(a, elem, key)?;
    s.parse().map_err(|_| format!("<{elem}> `{key}`=\"{s}\" is not a number"))
}

fn number_or<T: std::str::FromStr>(
    a: &BTreeMap<String, String>,
    elem: &str,
    key: &str,
    default: T,
) -> Result<T, String> {
    if a.contains_key(key) {
        number(a, elem, key)
    } else {
        Ok(default)
    }
}

/// A polyline moved sideways by `d` m (left positive), segment by segment (joints not mitred).
pub fn offset_polyline(shape: &[Point], d: f64) -> Vec<Point> {
    let mut out = Vec::with_capacity(shape.len() * 2);
    for w in shape.windows(2) {
        let (dx, dy) = (w[1][0] - w[0][0], w[1][1] - w[0][1]);
        let len = dx.hypot(dy).max(1e-9);
        let (nx, ny) = (-dy / len * d, dx / len * d);
        out.push([w[0][0] + nx, w[0][1] + ny]);
        out.push([w[1][0] + nx, w[1][1] + ny]);
    }
    out
}

/// `x,y[,z] x,y[,z] …` → points (z dropped).
pub fn parse_shape(s: &str) -> Result<Vec<Point>, String> {
    s.split_whitespace()
        .map(|p| {
            let mut it = p.split(',').map(str::parse::<f64>);
            match (it.next(), it.next()) {
                (Some(Ok(x)), Some(Ok(y))) => Ok([x, y]),
                _ => Err(format!("bad shape point `{p}`")),
            }
        })
        .collect()
}

fn parse_edge(e: &BytesStart) -> Result<Edge, String> {
    let a = attrs(e)?;
    Ok(Edge {
        id: required(&a, "edge", "id")?.to_string(),
        function: a.get("function").cloned().unwrap_or_default(),
        from: a.get("from").cloned().unwrap_or_default(),
        to: a.get("to").cloned().unwrap_or_default(),
        priority: number_or(&a, "edge", "priority", -1)?,
        lanes: Vec::new(),
    })
}

/// SUMO's default lane width when a lane does not state one, m.
const SUMO_DEFAULT_LANE_WIDTH: f64 = 3.2;

fn parse_lane(e: &BytesStart) -> Result<Lane, String> {
    let a = attrs(e)?;
    Ok(Lane {
        id: required(&a, "lane", "id")?.to_string(),
        index: number(&a, "lane", "index")?,
        speed: number(&a, "lane", "speed")?,
        length: number(&a, "lane", "length")?,
        width: number_or(&a, "lane", "width", SUMO_DEFAULT_LANE_WIDTH)?,
        shape: parse_shape(required(&a, "lane", "shape")?)?,
        allow: a.get("allow").cloned().unwrap_or_default(),
        disallow: a.get("disallow").cloned().unwrap_or_default(),
    })
}

fn parse_junction(e: &BytesStart) -> Result<Junction, String> {
    let a = attrs(e)?;
    Ok(Junction {
        id: required(&a, "junction", "id")?.to_string(),
        kind: a.get("type").cloned().unwrap_or_default(),
        center: [number(&a, "junction", "x")?, number(&a, "junction", "y")?],
        shape: a.get("shape").map(|s| parse_shape(s)).transpose()?.unwrap_or_default(),
        foes: Vec::new(),
        response: Vec::new(),
    })
}

/// `<request index="i" response="0110" foes="0111"/>`: bit strings whose last character is link 0.
fn parse_request(e: &BytesStart) -> Result<(usize, Vec<bool>, Vec<bool>), String> {
    let a = attrs(e)?;
    let bits = |key: &str| -> Result<Vec<bool>, String> {
        required(&a, "request", key)?
            .chars()
            .rev()
            .map(|c| match c {
                '0' => Ok(false),
                '1' => Ok(true),
                other => Err(format!("<request> `{key}` has `{other}`: expected 0/1")),
            })
            .collect()
    };
    Ok((number(&a, "request", "index")?, bits("response")?, bits("foes")?))
}

fn parse_connection(e: &BytesStart) -> Result<Connection, String> {
    let a = attrs(e)?;
    Ok(Connection {
        from: required(&a, "connection", "from")?.to_string(),
        to: required(&a, "connection", "to")?.to_string(),
        from_lane: number(&a, "connection", "fromLane")?,
        to_lane: number(&a, "connection", "toLane")?,
        dir: a.get("dir").cloned().unwrap_or_default(),
        via: a.get("via").cloned().unwrap_or_default(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const NET: &str = r#"<net version="1.9">
        <edge id=":C_0" function="internal"><lane id=":C_0_0" index="0" speed="6.5" length="9.1" shape="0,0 1,1"/></edge>
        <edge id="A2C" from="A" to="C" priority="3">
            <lane id="A2C_0" index="0" speed="13.89" length="100.00" width="3.50" shape="-100,-1.75 0,-1.75"/>
        </edge>
        <edge id="C2B" from="C" to="B" priority="3">
            <lane id="C2B_0" index="0" speed="13.89" length="100.00" width="3.50" shape="0,-1.75 100,-1.75,0"/>
        </edge>
        <junction id="A" type="dead_end" x="-100.00" y="0.00"/>
        <junction id="C" type="priority" x="0.00" y="0.00" shape="1,1 -1,1 -1,-1">
            <request index="0" response="10" foes="10" cont="0"/>
            <request index="1" response="00" foes="01" cont="0"/>
        </junction>
        <connection from="A2C" to="C2B" fromLane="0" toLane="0" via=":C_0_0" dir="s" state="M"/>
        <connection from=":C_0" to="C2B" fromLane="0" toLane="0" dir="s" state="M"/>
    </net>"#;

    #[test]
    fn parses_edges_lanes_junctions_and_connections() {
        let net = Net::parse(NET, Path::new("x.net.xml")).unwrap();
        assert_eq!(net.edges.len(), 3);
        assert!(net.edges[":C_0"].is_internal());
        let lane = &net.edges["C2B"].lanes[0];
        assert_eq!((lane.width, lane.length, lane.speed), (3.5, 100.0, 13.89));
        assert_eq!(lane.shape, vec![[0.0, -1.75], [100.0, -1.75]]);
        assert_eq!(net.edges[":C_0"].lanes[0].width, SUMO_DEFAULT_LANE_WIDTH);
        assert_eq!(net.junctions["C"].kind, "priority");
        assert_eq!(net.junctions["C"].foes, vec![vec![false, true], vec![true, false]]);
        assert_eq!(net.junctions["C"].response, vec![vec![false, true], vec![false, false]], "link 0 yields to 1");
        assert_eq!(net.link_index("A2C", "C2B"), Some(0));
        assert_eq!(net.connections.len(), 1, "internal-lane connections are dropped");
        assert!(net.connected("A2C", "C2B") && !net.connected("C2B", "A2C"));
        assert_eq!(net.source_edges().iter().map(|e| e.id.as_str()).collect::<Vec<_>>(), ["A2C"]);
        let (lo, hi) = net.bounds();
        assert_eq!((lo, hi), ([-100.0, -1.75], [100.0, 1.0]));
    }

    #[test]
    fn malformed_net_names_the_file_and_the_problem() {
        let err =
            Net::parse("<net><edge id=\"a\"><lane id=\"a_0\" index=\"x\"/></edge></net>", Path::new("bad.net.xml"))
                .unwrap_err()
                .to_string();
        assert!(err.contains("bad.net.xml") && err.contains("index"), "{err}");
        let err = Net::parse("<net></net>", Path::new("empty.net.xml")).unwrap_err().to_string();
        assert!(err.contains("not a SUMO network"), "{err}");
        let err = Net::parse("<net><edge id=\"a\"></net>", Path::new("cut.net.xml")).unwrap_err().to_string();
        assert!(err.contains("cut.net.xml") && err.contains("malformed"), "{err}");
    }
}
