use std::time::Instant;
use wholearm::scenario::Scenario;
use wholearm::shard::ShardPhysics;
fn main() {
    let sc = Scenario::load(std::env::args().nth(1).unwrap()).unwrap();
    let k = 1usize;
    for amp in [0.0f32, 0.1, 0.3, 1.0] {
        let starts = vec![[0.0, 0.48, 0.0]; k];
        let mut sh = ShardPhysics::build(&sc, k, &starts);
        let n = 3000;
        let mut seed = 1u32;
        let t = Instant::now();
        let mut tgt = [0.0f32; 6];
        for i in 0..n {
            if i % 16 == 0 {
                for (q, t) in tgt.iter_mut().enumerate() {
                    seed = seed.wrapping_mul(1664525).wrapping_add(1013904223);
                    let r = (seed >> 8) as f32 / (1u32 << 24) as f32;
                    *t = (*t + amp * (r - 0.5)).clamp(-0.3, 2.3);
                    let h = sh.envs[0].links[q].2;
                    let s = if q < 3 { 1.0 } else { -1.0 };
                    let l = &sc.robot.links[q % 3];
                    if let Some(j) = sh.joints.get_mut(h, true) { j.data.as_revolute_mut().unwrap().set_motor_position(s * *t, l.kp, l.kd); }
                }
            }
            sh.step();
        }
        let us = t.elapsed().as_secs_f64() * 1e6 / (n * k) as f64;
        println!("amp {amp}: {us:.2} us/env-step");
    }
}
