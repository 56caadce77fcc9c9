use uavbeam::scenario::{Scenario, WorldParams};
use uavbeam::tracker::TrackerParams;
fn main() {
    let mut world = WorldParams::default();
    world.gps.sigma_h_m = 5.0; world.egi.sigma_pos_h_m = 5.0; world.egi.sigma_att_deg = 0.05; world.snr_db = 10.0;
    let tp = TrackerParams::default();
    for scheme in uavbeam::schemes::names() {
        let (mut g, mut e2, mut n, mut pil, mut it) = (0.0, 0.0, 0.0, 0.0, 0.0);
        let t0 = std::time::Instant::now();
        for seed in 0..50 {
            let mut sc = Scenario::new(world.clone(), tp.clone(), scheme, seed).unwrap();
            for _ in 0..20 {
                let r = sc.step().unwrap();
                g += r.gain; let e = r.err(); e2 += e[0]*e[0] + e[1]*e[1]; n += 1.0;
                pil += r.report.pilots as f64; it += r.report.iterations as f64;
            }
        }
        println!("{scheme:18} gain {:.4} rmse {:.5} pilots {:.1} iters {:.1}  {:.1} us/block", g/n, (e2/n/2.0).sqrt(), pil/n, it/n, t0.elapsed().as_secs_f64()*1e6/n);
    }
}
