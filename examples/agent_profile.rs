// Temporary profiling helper (not committed).
use dqgat::agent::nets::{Mode, QNet, QNetConfig, Variant};
use dqgat::bench::infer::synthetic_batch;
use std::time::Instant;
use tch::{nn, Device, Kind};

fn time<T>(label: &str, n: usize, mut f: impl FnMut() -> T) {
    f();
    let mut v = vec![];
    for _ in 0..n {
        let t = Instant::now();
        drop(f());
        v.push(t.elapsed().as_secs_f64() * 1e3);
    }
    v.sort_by(f64::total_cmp);
    println!("{label:40} median {:8.1} ms  min {:8.1}", v[v.len() / 2], v[0]);
}

fn learner_step() {
    use dqgat::agent::d3qn::{D3qn, D3qnConfig};
    let mut replay = dqgat::bench::learner::filled_replay(&QNetConfig::cpu(Variant::DqGat), 512, 32, 512).unwrap();
    for shares in [false, true, false, true] {
        let cfg = D3qnConfig { target_shares_bev_encoder: shares, ..D3qnConfig::default() };
        let mut learner = D3qn::new(&QNetConfig::cpu(Variant::DqGat), cfg, Device::Cpu).unwrap();
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0);
        let batch = replay.sample(128, &mut rng).unwrap();
        time(&format!("learn (shares={shares})"), 5, || learner.learn(&batch).unwrap());
        time("train_step (sample+learn)", 5, || learner.train_step(&mut replay).unwrap());
    }
    time("sample 128", 8, || replay.sample(128, &mut <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(1)).unwrap());
}

fn main() {
    if std::env::var("LEARN").is_ok() {
        tch::set_num_threads(std::env::var("T").ok().and_then(|t| t.parse().ok()).unwrap_or(2));
        return learner_step();
    }
    tch::set_num_threads(std::env::var("T").ok().and_then(|t| t.parse().ok()).unwrap_or(2));
    let b: i64 = std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(128);
    let cfg = QNetConfig::cpu(Variant::DqGat);
    let vs = nn::VarStore::new(Device::Cpu);
    let net = QNet::new(&vs.root(), &cfg).unwrap();
    let obs = synthetic_batch(&cfg, b, 0);
    let obs = dqgat::agent::Observation { bev: obs.bev.to_kind(Kind::Uint8), ..obs };
    time("u8->float", 5, || obs.bev.to_kind(Kind::Float));
    let f = obs.bev.to_kind(Kind::Float);
    time("avgpool", 5, || f.avg_pool2d([2, 2], [2, 2], [0, 0], false, true, None));
    let u = &obs.bev;
    let [bb, c, h, w] = u.size()[..] else { panic!() };
    time("u8 sum_dim 6d", 5, || u.reshape([bb, c, h / 2, 2, w / 2, 2]).sum_dim_intlist([3, 5].as_slice(), false, Kind::Uint8));
    time("u8 two-step adds", 5, || {
        let rows = u.reshape([bb, c, h / 2, 2, w]);
        let r = rows.select(3, 0) + rows.select(3, 1);
        let cols = r.reshape([bb, c, h / 2, w / 2, 2]);
        (cols.select(4, 0) + cols.select(4, 1)).to_kind(Kind::Float) * 0.25
    });
    println!("mkldnn {} mkl {} openmp {}", tch::utils::has_mkldnn(), tch::utils::has_mkl(), tch::utils::has_openmp());
    let pooled = tch::no_grad(|| u.to_kind(Kind::Float).avg_pool2d([2, 2], [2, 2], [0, 0], false, true, None));
    time("encode_bev eval float pooled input (k=1)", 5, || {
        let mut c2 = cfg.clone();
        c2.bev.input_pool = 1;
        let _ = c2;
        tch::no_grad(|| pooled.apply(&tch::nn::func(|x| x.shallow_clone())))
    });
    {
        let vs2 = nn::VarStore::new(Device::Cpu);
        let mut c2 = cfg.bev.clone();
        c2.input_pool = 1;
        let enc = dqgat::agent::nets::bev_encoder::BevEncoder::new(vs2.root(), &c2);
        time("convs only nchw eval", 5, || tch::no_grad(|| enc.forward(&pooled, Mode::EVAL)));
        time("convs only nchw fwd+bwd train", 5, || enc.forward(&pooled, Mode::TRAIN).sum(Kind::Float).backward());
        dqgat::agent::nets::bev_encoder::convert_to_channels_last(&vs2);
        let cl = dqgat::agent::nets::bev_encoder::channels_last(&pooled);
        time("convs only channels-last eval", 5, || tch::no_grad(|| enc.forward(&cl, Mode::EVAL)));
        time("convs only channels-last fwd+bwd train", 5, || enc.forward(&cl, Mode::TRAIN).sum(Kind::Float).backward());
    }
    time("encode_bev eval nograd", 5, || tch::no_grad(|| net.encode_bev(&obs.bev, Mode::EVAL).unwrap()));
    time("encode_bev train nograd", 5, || tch::no_grad(|| net.encode_bev(&obs.bev, Mode::TRAIN).unwrap()));
    time("forward train nograd", 5, || tch::no_grad(|| net.q_values(&obs, Mode::TRAIN).unwrap()));
    let z = tch::no_grad(|| net.encode_bev(&obs.bev, Mode::EVAL).unwrap());
    time("head from z nograd", 5, || tch::no_grad(|| net.forward_from_bev_features(&z, &obs, Mode::TRAIN).unwrap().q));
    time("forward+backward train", 5, || {
        let q = net.q_values(&obs, Mode::TRAIN).unwrap();
        q.sum(Kind::Float).backward();
    });
    time("encode_bev fwd+bwd", 5, || {
        let z = net.encode_bev(&obs.bev, Mode::TRAIN).unwrap();
        z.sum(Kind::Float).backward();
    });
}
