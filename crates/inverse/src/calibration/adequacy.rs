//! The paper's statistical adequacy test of a model against replicated
//! experiments: Cochran's test for homogeneity of the row variances, then
//! Fisher's test comparing the lack-of-fit (adequacy) variance with the
//! reproducibility variance.
//!
//! The input is a table of `N` rows (experimental conditions), each with the
//! same number `n >= 2` of replicate measurements, and one model prediction
//! per row. `D` is the number of model parameters fitted to this same table
//! (`D = 0` for a model that was not tuned on these rows); `D < N` is
//! required so that the adequacy variance has at least one degree of freedom.
//!
//! With `ȳ_j` the mean of row `j`, `s_j²` its sample variance (denominator
//! `n - 1`) and `ŷ_j` the model value:
//!
//! * Cochran: `G = max_j s_j² / Σ_j s_j²`, compared with
//!   `G_crit = F / (F + N - 1)`, where `F` is the upper `α/N` quantile of
//!   `F(n - 1, (N - 1)(n - 1))`. The row variances are homogeneous when
//!   `G <= G_crit`. This closed form is exact for the textbook Cochran table
//!   (it is the Bonferroni bound that the table is built from); the reported
//!   `cochran_p_value` is the matching Bonferroni upper bound
//!   `min(1, N · P[F(n-1, (N-1)(n-1)) > G (N-1) / (1-G)])`, so
//!   `homogeneous` and `cochran_p_value >= alpha` agree.
//! * Reproducibility variance `s_y² = Σ_j Σ_i (y_ji - ȳ_j)² / (N (n - 1))`,
//!   with `N (n - 1)` degrees of freedom.
//! * Adequacy variance `s_ad² = n Σ_j (ȳ_j - ŷ_j)² / (N - D)`, with `N - D`
//!   degrees of freedom.
//! * Fisher: `F = s_ad² / s_y²` against the upper `α` quantile of
//!   `F(N - D, N (n - 1))`; the model is adequate when `F <= F_crit`, and
//!   `p_value = P[F(N - D, N (n - 1)) > F]`.
//!
//! Quantiles are computed, never tabulated: the upper tail of the F
//! distribution is the regularised incomplete beta function
//! `P[F(d1, d2) > x] = I_{d2 / (d2 + d1 x)}(d2 / 2, d1 / 2)` (statrs
//! `beta_reg`, available with statrs' default features off), and the
//! quantile is found by bisection on that tail, seeded by statrs'
//! `FisherSnedecor::inverse_cdf`. Working on the upper tail directly keeps
//! full relative precision for the small tail areas (`α/N`) Cochran needs.

use schemars::JsonSchema;
use serde::Serialize;

use crate::error::AdequacyError;
use crate::numerics::stats::{check_alpha, f_upper_quantile, f_upper_tail};

/// The significance level used by the paper (and by default).
pub const DEFAULT_ALPHA: f64 = 0.05;

/// The outcome of the adequacy test. Field names are part of the serialised
/// format.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct AdequacyReport {
    /// Significance level used for both tests.
    pub alpha: f64,
    /// Number of rows `N`.
    pub rows: usize,
    /// Replicates per row `n`.
    pub replicates: usize,
    /// Cochran's statistic `max s_j² / Σ s_j²`.
    pub cochran_g: f64,
    /// Critical value of Cochran's statistic at `alpha`.
    pub cochran_g_crit: f64,
    /// Bonferroni upper bound of Cochran's p-value (see module doc).
    pub cochran_p_value: f64,
    /// `cochran_g <= cochran_g_crit`: the row variances are homogeneous.
    pub homogeneous: bool,
    /// Reproducibility variance `s_y²`.
    pub s2_reproducibility: f64,
    /// Adequacy (lack-of-fit) variance `s_ad²`.
    pub s2_adequacy: f64,
    /// Fisher's statistic `s_ad² / s_y²`.
    pub fisher_f: f64,
    /// Upper `alpha` quantile of `F(df_adequacy, df_reproducibility)`.
    pub fisher_f_crit: f64,
    /// `fisher_f <= fisher_f_crit`: the model is adequate.
    pub adequate: bool,
    /// `N - D`.
    pub df_adequacy: usize,
    /// `N (n - 1)`.
    pub df_reproducibility: usize,
    /// `P[F(df_adequacy, df_reproducibility) > fisher_f]`.
    pub p_value: f64,
}

/// Critical value of Cochran's G for `rows` rows of `replicates` replicates
/// at significance `alpha`: `F / (F + rows - 1)` with `F` the upper
/// `alpha / rows` quantile of `F(replicates - 1, (rows - 1)(replicates - 1))`.
pub fn cochran_critical(alpha: f64, rows: usize, replicates: usize) -> Result<f64, AdequacyError> {
    check_alpha(alpha)?;
    if rows < 2 {
        return Err(AdequacyError::TooFewRows(rows));
    }
    if replicates < 2 {
        return Err(AdequacyError::TooFewReplicates(replicates));
    }
    let nu = (replicates - 1) as f64;
    let k = rows as f64;
    let f = f_upper_quantile(alpha / k, nu, (k - 1.0) * nu)?;
    Ok(f / (f + k - 1.0))
}

/// Run Cochran's and Fisher's tests (see the module doc).
///
/// `rows[j]` holds the replicates of row `j` (all rows the same length
/// `n >= 2`), `model[j]` the model value of row `j`, `fitted_parameters` is
/// `D` (`D < N`), `alpha` the significance level ([`DEFAULT_ALPHA`] in the
/// paper).
pub fn adequacy_test<R: AsRef<[f64]>>(
    rows: &[R],
    model: &[f64],
    fitted_parameters: usize,
    alpha: f64,
) -> Result<AdequacyReport, AdequacyError> {
    check_alpha(alpha)?;
    let n_rows = rows.len();
    if n_rows < 2 {
        return Err(AdequacyError::TooFewRows(n_rows));
    }
    let n_rep = rows[0].as_ref().len();
    if n_rep < 2 {
        return Err(AdequacyError::TooFewReplicates(n_rep));
    }
    for (row, r) in rows.iter().enumerate() {
        let r = r.as_ref();
        if r.len() != n_rep {
            return Err(AdequacyError::RaggedReplicates {
                row,
                expected: n_rep,
                found: r.len(),
            });
        }
        if let Some((replicate, &value)) = r.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(AdequacyError::NonFiniteReplicate {
                row,
                replicate,
                value,
            });
        }
    }
    if model.len() != n_rows {
        return Err(AdequacyError::ModelLength {
            rows: n_rows,
            found: model.len(),
        });
    }
    if let Some((row, &value)) = model.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(AdequacyError::NonFiniteModel { row, value });
    }
    if fitted_parameters >= n_rows {
        return Err(AdequacyError::TooManyParameters {
            fitted: fitted_parameters,
            rows: n_rows,
        });
    }

    let n = n_rep as f64;
    let k = n_rows as f64;
    let mut means = Vec::with_capacity(n_rows);
    let mut sums_of_squares = Vec::with_capacity(n_rows);
    for r in rows {
        let r = r.as_ref();
        let mean = r.iter().sum::<f64>() / n;
        let ss: f64 = r.iter().map(|y| (y - mean) * (y - mean)).sum();
        means.push(mean);
        sums_of_squares.push(ss);
    }
    let total_ss: f64 = sums_of_squares.iter().sum();
    if total_ss.is_nan() || total_ss <= 0.0 {
        return Err(AdequacyError::NoReplicateScatter);
    }

    // Cochran: the ratio of variances equals the ratio of sums of squares
    // (common denominator n - 1).
    let max_ss = sums_of_squares.iter().cloned().fold(0.0_f64, f64::max);
    let cochran_g = max_ss / total_ss;
    let cochran_g_crit = cochran_critical(alpha, n_rows, n_rep)?;
    let nu = n - 1.0;
    let f_equiv = if cochran_g < 1.0 {
        cochran_g * (k - 1.0) / (1.0 - cochran_g)
    } else {
        f64::INFINITY
    };
    let cochran_p_value = (k * f_upper_tail(f_equiv, nu, (k - 1.0) * nu)?).min(1.0);
    let homogeneous = cochran_g <= cochran_g_crit;

    // Fisher.
    let df_reproducibility = n_rows * (n_rep - 1);
    let df_adequacy = n_rows - fitted_parameters;
    let s2_reproducibility = total_ss / df_reproducibility as f64;
    let lack_of_fit: f64 = means
        .iter()
        .zip(model)
        .map(|(m, y)| (m - y) * (m - y))
        .sum();
    let s2_adequacy = n * lack_of_fit / df_adequacy as f64;
    let fisher_f = s2_adequacy / s2_reproducibility;
    let (d1, d2) = (df_adequacy as f64, df_reproducibility as f64);
    let fisher_f_crit = f_upper_quantile(alpha, d1, d2)?;
    let p_value = f_upper_tail(fisher_f, d1, d2)?;

    Ok(AdequacyReport {
        alpha,
        rows: n_rows,
        replicates: n_rep,
        cochran_g,
        cochran_g_crit,
        cochran_p_value,
        homogeneous,
        s2_reproducibility,
        s2_adequacy,
        fisher_f,
        fisher_f_crit,
        adequate: fisher_f <= fisher_f_crit,
        df_adequacy,
        df_reproducibility,
        p_value,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Relative agreement to 4 significant figures of a tabulated value
    /// (the table rounds to the 4th figure, so allow half a unit there).
    fn assert_sig4(got: f64, table: f64) {
        let digits = table.abs().log10().floor();
        let half_unit = 0.5 * 10f64.powf(digits - 3.0);
        assert!(
            (got - table).abs() <= half_unit * 1.0001,
            "got {got}, table {table}"
        );
    }

    #[test]
    fn f_quantiles_match_f_tables() {
        for (alpha, d1, d2) in [
            (0.05, 1.0, 1.0),
            (0.05, 2.0, 10.0),
            (0.05, 5.0, 12.0),
            (0.05, 3.0, 12.0),
            (0.01, 4.0, 20.0),
        ] {
            println!(
                "F_{}({d1}, {d2}) = {:.6}",
                1.0 - alpha,
                f_upper_quantile(alpha, d1, d2).unwrap()
            );
        }
        println!(
            "G_crit(N = 6, n = 3) = {:.6}",
            cochran_critical(0.05, 6, 3).unwrap()
        );
        assert_sig4(f_upper_quantile(0.05, 1.0, 1.0).unwrap(), 161.4);
        assert_sig4(f_upper_quantile(0.05, 2.0, 10.0).unwrap(), 4.103);
        assert_sig4(f_upper_quantile(0.05, 5.0, 12.0).unwrap(), 3.106);
        assert_sig4(f_upper_quantile(0.05, 3.0, 12.0).unwrap(), 3.490);
        assert_sig4(f_upper_quantile(0.01, 4.0, 20.0).unwrap(), 4.431);
        assert_sig4(f_upper_quantile(0.05, 6.0, 18.0).unwrap(), 2.661);
        assert_sig4(f_upper_quantile(0.05, 4.0, 12.0).unwrap(), 3.259);
    }

    #[test]
    fn f_quantile_closed_form_d1_equal_2() {
        // For d1 = 2: P[F > x] = (1 + 2x/d2)^(-d2/2), so the quantile is
        // x = d2/2 (alpha^(-2/d2) - 1) exactly.
        for &(alpha, d2) in &[(0.05, 6.0), (0.01, 10.0), (0.05 / 6.0, 10.0), (1e-6, 3.0)] {
            let exact: f64 = d2 / 2.0 * (f64::powf(alpha, -2.0 / d2) - 1.0);
            let got = f_upper_quantile(alpha, 2.0, d2).unwrap();
            assert!((got - exact).abs() <= 1e-12 * exact, "{got} vs {exact}");
            let tail = f_upper_tail(got, 2.0, d2).unwrap();
            assert!((tail - alpha).abs() <= 1e-10 * alpha);
        }
    }

    #[test]
    fn cochran_critical_matches_textbook_table() {
        // Textbook Cochran tables, alpha = 0.05: N = 6 rows, n = 3 (nu = 2):
        // 0.6161; N = 3, n = 3: 0.8709; N = 4, n = 2 (nu = 1): 0.9065;
        // N = 9, n = 5 (nu = 4): 0.3584; N = 10, n = 5: 0.3311.
        assert!((cochran_critical(0.05, 6, 3).unwrap() - 0.6161).abs() < 1.5e-4);
        assert!((cochran_critical(0.05, 3, 3).unwrap() - 0.8709).abs() < 1.5e-4);
        assert!((cochran_critical(0.05, 4, 2).unwrap() - 0.9065).abs() < 1.5e-4);
        assert!((cochran_critical(0.05, 9, 5).unwrap() - 0.3584).abs() < 1.5e-4);
        assert!((cochran_critical(0.05, 10, 5).unwrap() - 0.3311).abs() < 1.5e-4);
        // Closed form for nu = 2: F = d2/2 (m^(2/d2) - 1) with m = N/alpha.
        let d2 = 10.0;
        let f = d2 / 2.0 * (f64::powf(120.0, 2.0 / d2) - 1.0);
        let g = f / (f + 5.0);
        assert!((cochran_critical(0.05, 6, 3).unwrap() - g).abs() < 1e-12);
    }

    #[test]
    fn hand_computed_small_table() {
        // Rows (n = 3 replicates):
        //   [1, 2, 3]: mean 2, SS 1+0+1 = 2, s² = 1
        //   [2, 4, 6]: mean 4, SS 4+0+4 = 8, s² = 4
        //   [3, 3, 6]: mean 4, SS 1+1+4 = 6, s² = 3
        // G = 4 / (1 + 4 + 3) = 0.5.
        // G_crit (N = 3, nu = 2): F(2, 4) upper 0.05/3 quantile solves
        //   (1 + x/2)^-2 = 1/60  ->  x = 2(sqrt(60) - 1) = 13.4919,
        //   G_crit = x / (x + 2) = 0.87091.
        // s_y² = (2 + 8 + 6) / (3 * 2) = 8/3.
        // Model [2.5, 4, 3]: mean - model = [-0.5, 0, 1], Σ² = 1.25;
        // D = 1: s_ad² = 3 * 1.25 / 2 = 1.875; F = 1.875 / (8/3) = 0.703125.
        // df = (2, 6): F_crit solves (1 + x/3)^-3 = 0.05 -> x = 3(20^(1/3) - 1)
        //   = 5.143253; p = (1 + 0.703125/3)^-3 = 1.234375^-3 = 0.531690.
        // Cochran p (Bonferroni): F_eq = 0.5 * 2 / 0.5 = 2,
        //   3 * (1 + 2/2)^-2 = 0.75.
        let rows = [[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [3.0, 3.0, 6.0]];
        let model = [2.5, 4.0, 3.0];
        let r = adequacy_test(&rows, &model, 1, DEFAULT_ALPHA).unwrap();
        let close = |a: f64, b: f64, tol: f64| assert!((a - b).abs() <= tol, "{a} vs {b}");
        close(r.cochran_g, 0.5, 1e-15);
        let x = 2.0 * (60f64.sqrt() - 1.0);
        close(r.cochran_g_crit, x / (x + 2.0), 1e-12);
        close(r.cochran_p_value, 0.75, 1e-12);
        assert!(r.homogeneous);
        close(r.s2_reproducibility, 8.0 / 3.0, 1e-15);
        close(r.s2_adequacy, 1.875, 1e-15);
        close(r.fisher_f, 0.703125, 1e-15);
        close(r.fisher_f_crit, 3.0 * (20f64.cbrt() - 1.0), 1e-12);
        close(r.p_value, 1.234375f64.powi(-3), 1e-12);
        assert!(r.adequate);
        assert_eq!((r.df_adequacy, r.df_reproducibility), (2, 6));
        assert_eq!((r.rows, r.replicates), (3, 3));
        assert_eq!(r.alpha, 0.05);

        // A model far off is rejected.
        let bad = adequacy_test(&rows, &[10.0, 10.0, 10.0], 1, 0.05).unwrap();
        assert!(!bad.adequate);
        assert!(bad.p_value < 1e-3);

        // One dominant variance fails Cochran.
        let het = [[1.0, 1.1, 0.9], [2.0, 2.1, 1.9], [0.0, 10.0, 20.0]];
        let r = adequacy_test(&het, &[1.0, 2.0, 10.0], 0, 0.05).unwrap();
        assert!(!r.homogeneous);
        assert!(r.cochran_p_value < 0.05);
    }

    #[test]
    fn report_field_names() {
        // An exhaustive destructuring (no `..`): fails to compile if a field
        // is renamed, added or removed; serde derives the names from these.
        let rows = [[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [3.0, 3.0, 6.0]];
        let AdequacyReport {
            alpha,
            rows: n_rows,
            replicates,
            cochran_g,
            cochran_g_crit,
            cochran_p_value,
            homogeneous,
            s2_reproducibility,
            s2_adequacy,
            fisher_f,
            fisher_f_crit,
            adequate,
            df_adequacy,
            df_reproducibility,
            p_value,
        } = adequacy_test(&rows, &[2.0, 4.0, 4.0], 0, 0.05).unwrap();
        assert_eq!((alpha, n_rows, replicates), (0.05, 3, 3));
        assert!(cochran_g <= cochran_g_crit && homogeneous && cochran_p_value > 0.05);
        assert_eq!(s2_adequacy, 0.0);
        assert_eq!(fisher_f, 0.0);
        assert!(s2_reproducibility > 0.0 && fisher_f_crit > 0.0 && adequate);
        assert_eq!((df_adequacy, df_reproducibility), (3, 6));
        assert_eq!(p_value, 1.0);
    }

    #[test]
    fn input_errors() {
        let model = [1.0, 2.0, 3.0];
        let ragged: Vec<Vec<f64>> = vec![vec![1.0, 2.0], vec![1.0, 2.0, 3.0], vec![1.0, 2.0]];
        assert_eq!(
            adequacy_test(&ragged, &model, 0, 0.05),
            Err(AdequacyError::RaggedReplicates {
                row: 1,
                expected: 2,
                found: 3
            })
        );
        let msg = adequacy_test(&ragged, &model, 0, 0.05)
            .unwrap_err()
            .to_string();
        assert!(msg.contains("row 1"), "{msg}");

        let single = [[1.0], [2.0], [3.0]];
        assert_eq!(
            adequacy_test(&single, &model, 0, 0.05),
            Err(AdequacyError::TooFewReplicates(1))
        );

        let ok = [[1.0, 2.0], [2.0, 3.0], [3.0, 5.0]];
        assert_eq!(
            adequacy_test(&ok, &model, 3, 0.05),
            Err(AdequacyError::TooManyParameters { fitted: 3, rows: 3 })
        );
        assert!(adequacy_test(&ok, &model, 2, 0.05).is_ok());

        let nan = [[1.0, 2.0], [2.0, f64::NAN], [3.0, 5.0]];
        assert!(matches!(
            adequacy_test(&nan, &model, 0, 0.05),
            Err(AdequacyError::NonFiniteReplicate {
                row: 1,
                replicate: 1,
                ..
            })
        ));
        assert!(matches!(
            adequacy_test(&ok, &[1.0, f64::INFINITY, 3.0], 0, 0.05),
            Err(AdequacyError::NonFiniteModel { row: 1, .. })
        ));
        assert_eq!(
            adequacy_test(&ok, &[1.0, 2.0], 0, 0.05),
            Err(AdequacyError::ModelLength { rows: 3, found: 2 })
        );
        assert_eq!(
            adequacy_test(&ok, &model, 0, 1.5),
            Err(AdequacyError::BadAlpha(1.5))
        );
        assert_eq!(
            adequacy_test(&[[1.0, 2.0]], &[1.0], 0, 0.05),
            Err(AdequacyError::TooFewRows(1))
        );
        assert_eq!(
            adequacy_test(&[[1.0, 1.0], [2.0, 2.0]], &[1.0, 2.0], 0, 0.05),
            Err(AdequacyError::NoReplicateScatter)
        );
    }

    /// The six published rows of the paper's Table 2
    /// (`data/table2-calibration.csv`): x_stop_1..3 and x_theory.
    const TABLE2: [([f64; 3], f64); 6] = [
        ([0.4036, 0.3985, 0.4012], 0.3974),
        ([0.4308, 0.4213, 0.4265], 0.4225),
        ([0.4485, 0.4529, 0.4495], 0.4468),
        ([0.3721, 0.3785, 0.3754], 0.3715),
        ([0.4245, 0.4112, 0.4192], 0.4147),
        ([0.4626, 0.4587, 0.4617], 0.4567),
    ];

    #[test]
    fn paper_table2_theory_column() {
        let rows: Vec<[f64; 3]> = TABLE2.iter().map(|(r, _)| *r).collect();
        let model: Vec<f64> = TABLE2.iter().map(|(_, t)| *t).collect();

        // The published last column: within-row sums of squares. Five rows
        // agree with the replicates; row 1 (42 cm3, 400 kPa) is published as
        // 5.268e-5 but its replicates give 4.526e-5 (a typo or OCR slip in
        // the paper: the statistics below use the replicates).
        let published_ss = [1.302e-5, 5.268e-5, 1.063e-5, 2.048e-5, 8.966e-5, 8.339e-6];
        for (j, ((r, _), ss_pub)) in TABLE2.iter().zip(published_ss).enumerate() {
            let mean = r.iter().sum::<f64>() / 3.0;
            let ss: f64 = r.iter().map(|y| (y - mean).powi(2)).sum();
            if j == 1 {
                assert!((ss - 4.526e-5).abs() < 1e-9, "{ss}");
            } else {
                assert!((ss - ss_pub).abs() <= 0.002 * ss_pub, "{ss} vs {ss_pub}");
            }
        }
        let total_ss = 1.302e-5 + 4.526e-5 + 1.064e-5 + 2.04867e-5 + 8.966e-5 + 8.34e-6;

        for d in [0usize, 2] {
            let r = adequacy_test(&rows, &model, d, DEFAULT_ALPHA).unwrap();
            println!(
                "Table 2 (6 published rows), D = {d}: G = {:.4} (G_crit {:.4}, p <= {:.3}, \
                 homogeneous {}), s_y^2 = {:.4e}, s_ad^2 = {:.4e}, F = {:.3} \
                 (F_crit({}, {}) = {:.3}, p = {:.3e}, adequate {})",
                r.cochran_g,
                r.cochran_g_crit,
                r.cochran_p_value,
                r.homogeneous,
                r.s2_reproducibility,
                r.s2_adequacy,
                r.fisher_f,
                r.df_adequacy,
                r.df_reproducibility,
                r.fisher_f_crit,
                r.p_value,
                r.adequate
            );
            // Cochran does not depend on the model or D.
            assert!((r.cochran_g - 8.966e-5 / total_ss).abs() < 1e-4);
            assert!(r.homogeneous);
            assert_eq!(r.df_reproducibility, 12);
        }
    }
}
