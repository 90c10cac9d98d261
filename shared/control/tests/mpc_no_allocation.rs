//! One MPC cycle (discretisation, DARE, condensing, QP solve) never touches
//! the heap. Counted per thread by `etna_alloc_counter`, so that the
//! test harness's own threads cannot make the count flaky.

use etna_control::mpc::{solve, MpcConfig, MpcModel, MpcStatus, MpcWorkspace, HORIZON};
use etna_control::NlcConfig;
#[global_allocator]
static ALLOC: etna_alloc_counter::CountingAllocator = etna_alloc_counter::CountingAllocator;

#[test]
fn mpc_cycle_does_not_allocate() {
    let nlc = NlcConfig::default();
    let config = MpcConfig {
        state_bound: [0.3, 0.12, 0.8],
        terminal_bound: [0.25, 0.1, 0.6],
        ..MpcConfig::default()
    };
    let model = MpcModel::new(&config, &nlc, 0.02).unwrap();
    let mut ws = MpcWorkspace::new(&model);
    let offset = [[0.001, -0.002, 0.003]; HORIZON];
    let mut e = [0.1, -0.05, 0.2];
    let mut statuses = [0usize; 2];
    let mut active = 0;

    etna_alloc_counter::assert_counter_installed();
    let ((), blocks) = etna_alloc_counter::allocations_during(|| {
        for k in 0..300 {
            let reference: [[f64; 2]; HORIZON] =
                std::array::from_fn(|i| [0.3, 0.9 * (0.02 * (k + i) as f64).sin()]);
            let nn = if k % 2 == 0 { Some(&offset) } else { None };
            let sol = solve(&model, &mut ws, &e, &[0.3, 0.999], &reference, nn);
            statuses[(sol.status == MpcStatus::Optimal) as usize] += 1;
            active += sol.active_constraints;
            e = sol.predicted[0];
            if k % 50 == 0 {
                e[1] += 0.05; // kicks that make the bounds bind
            }
        }
        // The infeasible path (ᵇỹ far outside 𝒳) and bad input.
        let reference = [[0.3, 0.2]; HORIZON];
        let sol = solve(
            &model,
            &mut ws,
            &[0.0, 0.5, 0.0],
            &[0.3, 0.2],
            &reference,
            None,
        );
        assert_eq!(sol.status, MpcStatus::Infeasible);
        let sol = solve(
            &model,
            &mut ws,
            &[f64::NAN, 0.0, 0.0],
            &[0.3, 0.2],
            &reference,
            None,
        );
        assert_eq!(sol.status, MpcStatus::InvalidInput);
    });
    assert_eq!(blocks, 0, "the MPC cycle allocated");
    assert!(statuses[1] > 250, "{statuses:?}");
    assert!(active > 0, "no constraint was ever active");
    eprintln!("{statuses:?} (infeasible or not, optimal), {active} active constraints in all");
}
