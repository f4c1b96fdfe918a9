// A C interface to SUMO's libsumo (Debian's libsumocpp) for dqgat's Rust side.
//
// Why a shim: libsumo's API is C++ (static methods, std::vector<std::string>, maps of
// shared_ptr<TraCIResult>), and a C++ exception that unwinds into Rust aborts the process. Every
// function here catches everything and returns a status: 0 ok, 1 a refused command (the
// simulation goes on, libsumo::TraCIException), 2 fatal (the simulation is gone). The message is
// in dq_error(). Results that are more than a number come back in dq_buffer() in TraCI's own
// binary layout (big-endian, as SUMO's TraCI server writes them), so the Rust side decodes them
// with the same codec as TraCI replies and both backends yield identical values.
//
// Not thread-safe, like libsumo itself: one simulation per process, driven by one thread at a time.

#include <libsumo/libsumo.h>

#include <cstdint>
#include <cstring>
#include <exception>
#include <string>
#include <vector>

namespace {

std::string g_error;
std::vector<uint8_t> g_buffer;

// One subscription as the Rust side made it, in the order made: results are written in this
// order, as SUMO's TraCI server does.
struct Subscription {
    int domain;          // CMD_GET_*_VARIABLE of the subscribed object
    std::string id;      // "" for the simulation
    int context_domain;  // -1 for a variable subscription
    std::vector<int> vars;
};
std::vector<Subscription> g_subscriptions;

constexpr int OK = 0;
constexpr int COMMAND = 1;
constexpr int FATAL = 2;

template <typename F>
int guarded(F f) {
    try {
        f();
        return OK;
    } catch (const libsumo::FatalTraCIError& e) {
        g_error = e.what();
        return FATAL;
    } catch (const libsumo::TraCIException& e) {
        g_error = e.what();
        return COMMAND;
    } catch (const std::exception& e) {
        g_error = e.what();
        return FATAL;
    } catch (...) {
        g_error = "unknown C++ exception in libsumo";
        return FATAL;
    }
}

// TraCI's big-endian writer (tcpip::Storage's layout).
struct Writer {
    std::vector<uint8_t>& out;
    void u8(int v) { out.push_back(static_cast<uint8_t>(v)); }
    void i32(int32_t v) {
        uint32_t u = static_cast<uint32_t>(v);
        for (int s = 24; s >= 0; s -= 8) out.push_back(static_cast<uint8_t>(u >> s));
    }
    void f64(double v) {
        uint64_t u;
        std::memcpy(&u, &v, sizeof u);
        for (int s = 56; s >= 0; s -= 8) out.push_back(static_cast<uint8_t>(u >> s));
    }
    void str(const std::string& s) {
        i32(static_cast<int32_t>(s.size()));
        out.insert(out.end(), s.begin(), s.end());
    }
    void strings(const std::vector<std::string>& v) {
        i32(static_cast<int32_t>(v.size()));
        for (const auto& s : v) str(s);
    }
    // A framed command: a length byte (or 0 and an int) covering itself and the id.
    void command(int id, const std::vector<uint8_t>& content) {
        size_t shortLen = 2 + content.size();
        if (shortLen <= 255) {
            u8(static_cast<int>(shortLen));
        } else {
            u8(0);
            i32(static_cast<int32_t>(6 + content.size()));
        }
        u8(id);
        out.insert(out.end(), content.begin(), content.end());
    }
};

// A typed TraCI value, as the TraCI server encodes the same variable.
void write_value(Writer& w, int var, const libsumo::TraCIResult* r) {
    if (auto d = dynamic_cast<const libsumo::TraCIDouble*>(r)) {
        w.u8(libsumo::TYPE_DOUBLE);
        w.f64(d->value);
    } else if (auto i = dynamic_cast<const libsumo::TraCIInt*>(r)) {
        w.u8(libsumo::TYPE_INTEGER);
        w.i32(i->value);
    } else if (auto s = dynamic_cast<const libsumo::TraCIString*>(r)) {
        w.u8(libsumo::TYPE_STRING);
        w.str(s->value);
    } else if (auto l = dynamic_cast<const libsumo::TraCIStringList*>(r)) {
        w.u8(libsumo::TYPE_STRINGLIST);
        w.strings(l->value);
    } else if (auto p = dynamic_cast<const libsumo::TraCIPosition*>(r)) {
        bool three = var == libsumo::VAR_POSITION3D;
        w.u8(three ? libsumo::POSITION_3D : libsumo::POSITION_2D);
        w.f64(p->x);
        w.f64(p->y);
        if (three) w.f64(p->z);
    } else if (auto rp = dynamic_cast<const libsumo::TraCIRoadPosition*>(r)) {
        w.u8(libsumo::POSITION_ROADMAP);
        w.str(rp->edgeID);
        w.f64(rp->pos);
        w.u8(rp->laneIndex);
    } else if (auto c = dynamic_cast<const libsumo::TraCIColor*>(r)) {
        w.u8(libsumo::TYPE_COLOR);
        w.u8(c->r);
        w.u8(c->g);
        w.u8(c->b);
        w.u8(c->a);
    } else if (auto dl = dynamic_cast<const libsumo::TraCIDoubleList*>(r)) {
        w.u8(libsumo::TYPE_DOUBLELIST);
        w.i32(static_cast<int32_t>(dl->value.size()));
        for (double v : dl->value) w.f64(v);
    } else {
        throw libsumo::TraCIException("variable " + std::to_string(var) +
                                      ": a result type the libsumo backend does not encode");
    }
}

// `vars` of one object: id, status, value each.
void write_vars(Writer& w, const std::vector<int>& vars, const libsumo::TraCIResults& results) {
    for (int var : vars) {
        w.u8(var);
        auto it = results.find(var);
        if (it == results.end() || !it->second) {
            w.u8(libsumo::RTYPE_ERR);
            w.u8(libsumo::TYPE_STRING);
            w.str("no value");
        } else {
            w.u8(libsumo::RTYPE_OK);
            write_value(w, var, it->second.get());
        }
    }
}

// The variable results of every subscribed object of `domain`, or null for an unknown domain.
const libsumo::SubscriptionResults all_results(int domain) {
    switch (domain) {
        case libsumo::CMD_GET_VEHICLE_VARIABLE: return libsumo::Vehicle::getAllSubscriptionResults();
        case libsumo::CMD_GET_JUNCTION_VARIABLE: return libsumo::Junction::getAllSubscriptionResults();
        case libsumo::CMD_GET_LANE_VARIABLE: return libsumo::Lane::getAllSubscriptionResults();
        case libsumo::CMD_GET_EDGE_VARIABLE: return libsumo::Edge::getAllSubscriptionResults();
        case libsumo::CMD_GET_SIM_VARIABLE: return {{"", libsumo::Simulation::getSubscriptionResults()}};
        default: throw libsumo::TraCIException("the libsumo backend does not subscribe to domain " + std::to_string(domain));
    }
}

const libsumo::ContextSubscriptionResults all_context_results(int domain) {
    switch (domain) {
        case libsumo::CMD_GET_VEHICLE_VARIABLE: return libsumo::Vehicle::getAllContextSubscriptionResults();
        case libsumo::CMD_GET_JUNCTION_VARIABLE: return libsumo::Junction::getAllContextSubscriptionResults();
        case libsumo::CMD_GET_LANE_VARIABLE: return libsumo::Lane::getAllContextSubscriptionResults();
        case libsumo::CMD_GET_EDGE_VARIABLE: return libsumo::Edge::getAllContextSubscriptionResults();
        default: throw libsumo::TraCIException("the libsumo backend does not subscribe around domain " + std::to_string(domain));
    }
}

// What a TraCI step reply carries: the number of responses, then one response command per
// subscription whose object still exists (SUMO drops the others, as its TraCI server does).
void write_step_results() {
    std::vector<std::pair<int, std::vector<uint8_t>>> responses;  // (response id, content)
    for (const auto& s : g_subscriptions) {
        std::vector<uint8_t> content;
        Writer w{content};
        w.str(s.id);
        if (s.context_domain < 0) {
            auto all = all_results(s.domain);
            auto it = all.find(s.id);
            if (it == all.end()) continue;
            w.u8(static_cast<int>(s.vars.size()));
            write_vars(w, s.vars, it->second);
            // RESPONSE_SUBSCRIBE_*_VARIABLE = CMD_GET_*_VARIABLE + 0x40.
            responses.emplace_back(s.domain + 0x40, std::move(content));
        } else {
            auto all = all_context_results(s.domain);
            auto it = all.find(s.id);
            if (it == all.end()) continue;
            w.u8(s.context_domain);
            w.u8(static_cast<int>(s.vars.size()));
            w.i32(static_cast<int32_t>(it->second.size()));
            for (const auto& object : it->second) {
                w.str(object.first);
                write_vars(w, s.vars, object.second);
            }
            // RESPONSE_SUBSCRIBE_*_CONTEXT = CMD_GET_*_VARIABLE - 0x10.
            responses.emplace_back(s.domain - 0x10, std::move(content));
        }
    }
    g_buffer.clear();
    Writer out{g_buffer};
    out.i32(static_cast<int32_t>(responses.size()));
    for (const auto& r : responses) out.command(r.first, r.second);
}

std::vector<std::string> strings_of(const char* const* v, int n) {
    std::vector<std::string> out;
    out.reserve(n);
    for (int i = 0; i < n; ++i) out.emplace_back(v[i]);
    return out;
}

std::vector<int> vars_of(const uint8_t* vars, int n) {
    return std::vector<int>(vars, vars + n);
}

void subscribe_variables(int domain, const std::string& id, const std::vector<int>& vars) {
    switch (domain) {
        case libsumo::CMD_GET_VEHICLE_VARIABLE: libsumo::Vehicle::subscribe(id, vars); break;
        case libsumo::CMD_GET_JUNCTION_VARIABLE: libsumo::Junction::subscribe(id, vars); break;
        case libsumo::CMD_GET_LANE_VARIABLE: libsumo::Lane::subscribe(id, vars); break;
        case libsumo::CMD_GET_EDGE_VARIABLE: libsumo::Edge::subscribe(id, vars); break;
        case libsumo::CMD_GET_SIM_VARIABLE: libsumo::Simulation::subscribe(vars); break;
        default: throw libsumo::TraCIException("the libsumo backend does not subscribe to domain " + std::to_string(domain));
    }
}

void subscribe_context(int domain, const std::string& id, int context_domain, double radius, const std::vector<int>& vars) {
    switch (domain) {
        case libsumo::CMD_GET_VEHICLE_VARIABLE: libsumo::Vehicle::subscribeContext(id, context_domain, radius, vars); break;
        case libsumo::CMD_GET_JUNCTION_VARIABLE: libsumo::Junction::subscribeContext(id, context_domain, radius, vars); break;
        case libsumo::CMD_GET_LANE_VARIABLE: libsumo::Lane::subscribeContext(id, context_domain, radius, vars); break;
        case libsumo::CMD_GET_EDGE_VARIABLE: libsumo::Edge::subscribeContext(id, context_domain, radius, vars); break;
        default: throw libsumo::TraCIException("the libsumo backend does not subscribe around domain " + std::to_string(domain));
    }
}

}  // namespace

extern "C" {

const char* dq_error() { return g_error.c_str(); }

const uint8_t* dq_buffer(size_t* len) {
    *len = g_buffer.size();
    return g_buffer.data();
}

// `args`: SUMO's options without the binary. libsumo's start() drops its first word.
int dq_start(const char* const* args, int n) {
    return guarded([&] {
        std::vector<std::string> cmd{"sumo"};
        auto rest = strings_of(args, n);
        cmd.insert(cmd.end(), rest.begin(), rest.end());
        g_subscriptions.clear();
        libsumo::Simulation::start(cmd);
    });
}

int dq_load(const char* const* args, int n) {
    return guarded([&] {
        g_subscriptions.clear();
        libsumo::Simulation::load(strings_of(args, n));
    });
}

int dq_is_loaded(int* out) {
    return guarded([&] { *out = libsumo::Simulation::isLoaded() ? 1 : 0; });
}

// One step (`time` 0) or up to `time`; the step's subscription results in dq_buffer().
int dq_step(double time) {
    return guarded([&] {
        libsumo::Simulation::step(time);
        write_step_results();
    });
}

// As in TraCI's pipelined message, a refused speed (the vehicle has left) does not stop the step.
int dq_set_speed_and_step(const char* vehicle, double speed) {
    return guarded([&] {
        try {
            libsumo::Vehicle::setSpeed(vehicle, speed);
        } catch (const libsumo::TraCIException&) {
        }
        libsumo::Simulation::step();
        write_step_results();
    });
}

int dq_time(double* out) {
    return guarded([&] { *out = libsumo::Simulation::getTime(); });
}

int dq_version(int* api) {
    return guarded([&] {
        auto v = libsumo::Simulation::getVersion();
        *api = v.first;
        g_buffer.assign(v.second.begin(), v.second.end());
    });
}

int dq_subscribe(int domain, const char* id, const uint8_t* vars, int n) {
    return guarded([&] {
        auto v = vars_of(vars, n);
        subscribe_variables(domain, id, v);
        g_subscriptions.push_back({domain, id, -1, v});
    });
}

int dq_subscribe_context(int domain, const char* id, int context_domain, double radius, const uint8_t* vars, int n) {
    return guarded([&] {
        auto v = vars_of(vars, n);
        subscribe_context(domain, id, context_domain, radius, v);
        g_subscriptions.push_back({domain, id, context_domain, v});
    });
}

int dq_add_route(const char* id, const char* const* edges, int n) {
    return guarded([&] { libsumo::Route::add(id, strings_of(edges, n)); });
}

// `f`: route, type, depart, departLane, departPos, departSpeed, arrivalLane, arrivalPos, arrivalSpeed.
int dq_add_vehicle(const char* id, const char* const* f) {
    return guarded([&] { libsumo::Vehicle::add(id, f[0], f[1], f[2], f[3], f[4], f[5], f[6], f[7], f[8]); });
}

// The ids as a TraCI string list.
int dq_vehicle_ids() {
    return guarded([&] {
        g_buffer.clear();
        Writer{g_buffer}.strings(libsumo::Vehicle::getIDList());
    });
}

int dq_arrived_ids() {
    return guarded([&] {
        g_buffer.clear();
        Writer{g_buffer}.strings(libsumo::Simulation::getArrivedIDList());
    });
}

int dq_set_speed(const char* id, double v) {
    return guarded([&] { libsumo::Vehicle::setSpeed(id, v); });
}

int dq_set_speed_mode(const char* id, int mode) {
    return guarded([&] { libsumo::Vehicle::setSpeedMode(id, mode); });
}

int dq_set_lane_change_mode(const char* id, int mode) {
    return guarded([&] { libsumo::Vehicle::setLaneChangeMode(id, mode); });
}

int dq_set_max_speed(const char* id, double v) {
    return guarded([&] { libsumo::Vehicle::setMaxSpeed(id, v); });
}

// Every collision as SUMO's TraCI server answers getCollisions: a compound of the count, then
// for each collider, victim, their types, their speeds, type, lane and position, every item typed.
int dq_collisions() {
    return guarded([&] {
        g_buffer.clear();
        Writer w{g_buffer};
        auto all = libsumo::Simulation::getCollisions();
        auto text = [&w](const std::string& s) { w.u8(libsumo::TYPE_STRING); w.str(s); };
        auto number = [&w](double v) { w.u8(libsumo::TYPE_DOUBLE); w.f64(v); };
        w.u8(libsumo::TYPE_COMPOUND);
        w.i32(static_cast<int32_t>(1 + 9 * all.size()));
        w.u8(libsumo::TYPE_INTEGER);
        w.i32(static_cast<int32_t>(all.size()));
        for (const auto& c : all) {
            text(c.collider);
            text(c.victim);
            text(c.colliderType);
            text(c.victimType);
            number(c.colliderSpeed);
            number(c.victimSpeed);
            text(c.type);
            text(c.lane);
            number(c.pos);
        }
    });
}

int dq_close() {
    return guarded([&] {
        g_subscriptions.clear();
        libsumo::Simulation::close();
    });
}

}  // extern "C"
