//! The SQP on 31 problems of the Hock–Schittkowski collection from their standard starting
//! points (Hock & Schittkowski 1981; the optimal values are the report's, except where a
//! later recomputation is more accurate, which is said per problem). Prints a table of
//! results and fails, listing the problems and reasons, if any problem does not converge
//! to its published optimum within 1e-6 relative.

use super::edited;
use ad::{Scalar, SingleWidth, VectorFn};
use solvers::{DenseNlp, NoObserver, Sqp, SqpSettings, SqpStatus};

const INF: f64 = f64::INFINITY;

/// Problem number; outputs are [f, c_1, …, c_m].
struct Hs(u32);

/// (n, m, x0, x bounds, constraint bounds, published optimum, source of the optimum)
type Spec = (usize, Vec<f64>, Vec<(f64, f64)>, Vec<(f64, f64)>, f64, &'static str);

const EQ: (f64, f64) = (0.0, 0.0);
const GE: (f64, f64) = (0.0, INF);
const FREE: (f64, f64) = (-INF, INF);

fn spec(p: u32) -> Spec {
    let s2 = 2f64.sqrt();
    let hs = "HS81";
    match p {
        6 => (2, vec![-1.2, 1.0], vec![FREE; 2], vec![EQ], 0.0, hs),
        7 => (2, vec![2.0, 2.0], vec![FREE; 2], vec![EQ], -(3f64.sqrt()), hs),
        9 => (2, vec![0.0, 0.0], vec![FREE; 2], vec![EQ], -0.5, hs),
        14 => (2, vec![2.0, 2.0], vec![FREE; 2], vec![EQ, GE], 9.0 - 2.875 * 7f64.sqrt(), hs),
        21 => (2, vec![-1.0, -1.0], vec![(2.0, 50.0), (-50.0, 50.0)], vec![GE], -99.96, hs),
        26 => (3, vec![-2.6, 2.0, 2.0], vec![FREE; 3], vec![EQ], 0.0, hs),
        27 => (3, vec![2.0; 3], vec![FREE; 3], vec![EQ], 0.04, hs),
        28 => (3, vec![-4.0, 1.0, 1.0], vec![FREE; 3], vec![EQ], 0.0, hs),
        35 => (3, vec![0.5; 3], vec![(0.0, INF); 3], vec![GE], 1.0 / 9.0, hs),
        39 => (4, vec![2.0; 4], vec![FREE; 4], vec![EQ; 2], -1.0, hs),
        40 => (4, vec![0.8; 4], vec![FREE; 4], vec![EQ; 3], -0.25, hs),
        42 => (4, vec![1.0; 4], vec![FREE; 4], vec![EQ; 2], 28.0 - 10.0 * s2, hs),
        46 => (5, vec![0.5 * s2, 1.75, 0.5, 2.0, 2.0], vec![FREE; 5], vec![EQ; 2], 0.0, hs),
        48 => (5, vec![3.0, 5.0, -3.0, 2.0, -2.0], vec![FREE; 5], vec![EQ; 2], 0.0, hs),
        51 => (5, vec![2.5, 0.5, 2.0, -1.0, 0.5], vec![FREE; 5], vec![EQ; 3], 0.0, hs),
        52 => (5, vec![2.0; 5], vec![FREE; 5], vec![EQ; 3], 1859.0 / 349.0, hs),
        71 => (4, vec![1.0, 5.0, 5.0, 1.0], vec![(1.0, 5.0); 4], vec![GE, EQ], 17.0140173, hs),
        73 => (4, vec![1.0; 4], vec![(0.0, INF); 4], vec![GE, GE, EQ], 29.894378, hs),
        76 => (4, vec![0.5; 4], vec![(0.0, INF); 4], vec![GE; 3], -4.681818181, hs),
        77 => (5, vec![2.0; 5], vec![FREE; 5], vec![EQ; 2], 0.24150513, hs),
        78 => (5, vec![-2.0, 1.5, 2.0, -1.0, -1.0], vec![FREE; 5], vec![EQ; 3], -2.91970041, hs),
        79 => (5, vec![2.0; 5], vec![FREE; 5], vec![EQ; 3], 0.0787768209, hs),
        80 => (
            5,
            vec![-2.0, 2.0, 2.0, -1.0, -1.0],
            vec![(-2.3, 2.3), (-2.3, 2.3), (-3.2, 3.2), (-3.2, 3.2), (-3.2, 3.2)],
            vec![EQ; 3],
            0.0539498478,
            hs,
        ),
        100 => (
            7,
            vec![1.0, 2.0, 0.0, 4.0, 0.0, 1.0, 1.0],
            vec![FREE; 7],
            vec![GE; 4],
            680.630057374402,
            "CEC2006 g09 (HS81: 680.6300573)",
        ),
        106 => (
            8,
            vec![5000.0, 5000.0, 5000.0, 200.0, 350.0, 150.0, 225.0, 425.0],
            [(100.0, 10000.0), (1000.0, 10000.0), (1000.0, 10000.0)].into_iter().chain([(10.0, 1000.0); 5]).collect(),
            vec![GE; 6],
            7049.24802052867,
            "CEC2006 g10 (HS81: 7049.330923)",
        ),
        108 => {
            (9, vec![1.0; 9], [FREE; 8].into_iter().chain([(0.0, INF)]).collect(), vec![GE; 13], -0.866025403784439, hs)
        }
        111 => (10, vec![-2.3; 10], vec![(-100.0, 100.0); 10], vec![EQ; 3], -47.76109026, hs),
        112 => (10, vec![0.1; 10], vec![(1e-6, INF); 10], vec![EQ; 3], -47.76109026, hs),
        113 => (
            10,
            vec![2.0, 3.0, 5.0, 5.0, 1.0, 2.0, 7.0, 3.0, 6.0, 10.0],
            vec![FREE; 10],
            vec![GE; 8],
            24.30620906818,
            "CEC2006 g07 (HS81: 24.3062091)",
        ),
        116 => (
            13,
            vec![0.5, 0.8, 0.9, 0.1, 0.14, 0.5, 489.0, 80.0, 650.0, 450.0, 150.0, 150.0, 150.0],
            vec![
                (0.1, 1.0),
                (0.1, 1.0),
                (0.1, 1.0),
                (1e-4, 0.1),
                (0.1, 0.9),
                (0.1, 0.9),
                (0.1, 1000.0),
                (0.1, 1000.0),
                (500.0, 1000.0),
                (0.1, 500.0),
                (1.0, 150.0),
                (1e-4, 150.0),
                (1e-4, 150.0),
            ],
            vec![GE; 15],
            97.58750955365044,
            "recomputed (TOMLAB; HS81: 97.588409)",
        ),
        118 => {
            let x0 = [20.0, 55.0, 15.0].into_iter().chain([20.0, 60.0, 20.0].repeat(4)).collect();
            let xb = [(8.0, 21.0), (43.0, 57.0), (3.0, 16.0)]
                .into_iter()
                .chain([(0.0, 90.0), (0.0, 120.0), (0.0, 60.0)].repeat(4))
                .collect();
            let g = [(0.0, 13.0), (0.0, 14.0), (0.0, 13.0)].repeat(4).into_iter().chain([GE; 5]).collect();
            (15, x0, xb, g, 664.8204500, hs)
        }
        _ => unreachable!("problem {p} is not in the bank"),
    }
}

const PROBLEMS: [u32; 31] = [
    6, 7, 9, 14, 21, 26, 27, 28, 35, 39, 40, 42, 46, 48, 51, 52, 71, 73, 76, 77, 78, 79, 80, 100, 106, 108, 111, 112,
    113, 116, 118,
];

/// Problem `p` as an NLP with its standard starting point.
///
/// The problems' derivatives come in one dual width each ([`SingleWidth`]): the 31
/// problems are one function of 2–15 inputs, and the exact widths compiled it ~35 times.
fn nlp_for(p: u32) -> (DenseNlp<SingleWidth<Hs>>, Vec<f64>) {
    let (n, x0, xb, gb, _, _) = spec(p);
    assert_eq!(x0.len(), n);
    let lo = |b: &[(f64, f64)]| b.iter().map(|b| b.0).collect();
    let hi = |b: &[(f64, f64)]| b.iter().map(|b| b.1).collect();
    (DenseNlp::new(SingleWidth(Hs(p)), lo(&xb), hi(&xb), lo(&gb), hi(&gb)), x0)
}

fn c<D: Scalar>(v: f64) -> D {
    D::cst(v)
}

impl VectorFn for Hs {
    fn n_in(&self) -> usize {
        spec(self.0).0
    }
    fn n_out(&self) -> usize {
        1 + spec(self.0).3.len()
    }
    fn eval<D: Scalar>(&self, x: &[D], y: &mut [D]) {
        let pi = std::f64::consts::PI;
        let s2 = 2f64.sqrt();
        let sq = |v: D| v * v;
        match self.0 {
            6 => {
                y[0] = sq(-x[0] + 1.0);
                y[1] = (x[1] - x[0] * x[0]) * 10.0;
            }
            7 => {
                y[0] = (x[0] * x[0]).ln_1p() - x[1];
                y[1] = sq(x[0] * x[0] + 1.0) + x[1] * x[1] - 4.0;
            }
            9 => {
                y[0] = (x[0] * (pi / 12.0)).sin() * (x[1] * (pi / 16.0)).cos();
                y[1] = x[0] * 4.0 - x[1] * 3.0;
            }
            14 => {
                y[0] = sq(x[0] - 2.0) + sq(x[1] - 1.0);
                y[1] = x[0] - x[1] * 2.0 + 1.0;
                y[2] = -(x[0] * x[0]) / 4.0 - x[1] * x[1] + 1.0;
            }
            21 => {
                y[0] = x[0] * x[0] * 0.01 + x[1] * x[1] - 100.0;
                y[1] = x[0] * 10.0 - x[1] - 10.0;
            }
            26 => {
                y[0] = sq(x[0] - x[1]) + sq(sq(x[1] - x[2]));
                y[1] = (x[1] * x[1] + 1.0) * x[0] + sq(sq(x[2])) - 3.0;
            }
            27 => {
                y[0] = sq(x[0] - 1.0) * 0.01 + sq(x[1] - x[0] * x[0]);
                y[1] = x[0] + x[2] * x[2] + 1.0;
            }
            28 => {
                y[0] = sq(x[0] + x[1]) + sq(x[1] + x[2]);
                y[1] = x[0] + x[1] * 2.0 + x[2] * 3.0 - 1.0;
            }
            35 => {
                y[0] = -x[0] * 8.0 - x[1] * 6.0 - x[2] * 4.0
                    + x[0] * x[0] * 2.0
                    + x[1] * x[1] * 2.0
                    + x[2] * x[2]
                    + x[0] * x[1] * 2.0
                    + x[0] * x[2] * 2.0
                    + 9.0;
                y[1] = -x[0] - x[1] - x[2] * 2.0 + 3.0;
            }
            39 => {
                y[0] = -x[0];
                y[1] = x[1] - x[0] * x[0] * x[0] - x[2] * x[2];
                y[2] = x[0] * x[0] - x[1] - x[3] * x[3];
            }
            40 => {
                y[0] = -(x[0] * x[1] * x[2] * x[3]);
                y[1] = x[0] * x[0] * x[0] + x[1] * x[1] - 1.0;
                y[2] = x[0] * x[0] * x[3] - x[2];
                y[3] = x[3] * x[3] - x[1];
            }
            42 => {
                y[0] = sq(x[0] - 1.0) + sq(x[1] - 2.0) + sq(x[2] - 3.0) + sq(x[3] - 4.0);
                y[1] = x[0] - 2.0;
                y[2] = x[2] * x[2] + x[3] * x[3] - 2.0;
            }
            46 => {
                y[0] = sq(x[0] - x[1]) + sq(x[2] - 1.0) + sq(sq(x[3] - 1.0)) + sq(x[4] - 1.0).powi(3);
                y[1] = x[0] * x[0] * x[3] + (x[3] - x[4]).sin() - 1.0;
                y[2] = x[1] + sq(sq(x[2])) * x[3] * x[3] - 2.0;
            }
            48 => {
                y[0] = sq(x[0] - 1.0) + sq(x[1] - x[2]) + sq(x[3] - x[4]);
                y[1] = x[0] + x[1] + x[2] + x[3] + x[4] - 5.0;
                y[2] = x[2] - (x[3] + x[4]) * 2.0 + 3.0;
            }
            51 | 52 => {
                let a = if self.0 == 51 { x[0] - x[1] } else { x[0] * 4.0 - x[1] };
                y[0] = sq(a) + sq(x[1] + x[2] - 2.0) + sq(x[3] - 1.0) + sq(x[4] - 1.0);
                y[1] = x[0] + x[1] * 3.0 - if self.0 == 51 { 4.0 } else { 0.0 };
                y[2] = x[2] + x[3] - x[4] * 2.0;
                y[3] = x[1] - x[4];
            }
            71 => {
                y[0] = x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2];
                y[1] = x[0] * x[1] * x[2] * x[3] - 25.0;
                y[2] = x[0] * x[0] + x[1] * x[1] + x[2] * x[2] + x[3] * x[3] - 40.0;
            }
            73 => {
                y[0] = x[0] * 24.55 + x[1] * 26.75 + x[2] * 39.0 + x[3] * 40.5;
                y[1] = x[0] * 2.3 + x[1] * 5.6 + x[2] * 11.1 + x[3] * 1.3 - 5.0;
                let r = (x[0] * x[0] * 0.28 + x[1] * x[1] * 0.19 + x[2] * x[2] * 20.5 + x[3] * x[3] * 0.62).sqrt();
                y[2] = x[0] * 12.0 + x[1] * 11.9 + x[2] * 41.8 + x[3] * 52.1 - 21.0 - r * 1.645;
                y[3] = x[0] + x[1] + x[2] + x[3] - 1.0;
            }
            76 => {
                y[0] = x[0] * x[0] + x[1] * x[1] * 0.5 + x[2] * x[2] + x[3] * x[3] * 0.5 - x[0] * x[2] + x[2] * x[3]
                    - x[0]
                    - x[1] * 3.0
                    + x[2]
                    - x[3];
                y[1] = -x[0] - x[1] * 2.0 - x[2] - x[3] + 5.0;
                y[2] = -x[0] * 3.0 - x[1] - x[2] * 2.0 + x[3] + 4.0;
                y[3] = x[1] + x[2] * 4.0 - 1.5;
            }
            77 => {
                y[0] = sq(x[0] - 1.0) + sq(x[0] - x[1]) + sq(x[2] - 1.0) + sq(sq(x[3] - 1.0)) + sq(x[4] - 1.0).powi(3);
                y[1] = x[0] * x[0] * x[3] + (x[3] - x[4]).sin() - 2.0 * s2;
                y[2] = x[1] + sq(sq(x[2])) * x[3] * x[3] - 8.0 - s2;
            }
            78 | 80 => {
                let prod = x[0] * x[1] * x[2] * x[3] * x[4];
                y[0] = if self.0 == 78 { prod } else { prod.exp() };
                y[1] = x.iter().fold(c::<D>(-10.0), |a, &v| a + v * v);
                y[2] = x[1] * x[2] - x[3] * x[4] * 5.0;
                y[3] = x[0] * x[0] * x[0] + x[1] * x[1] * x[1] + 1.0;
            }
            79 => {
                y[0] = sq(x[0] - 1.0) + sq(x[0] - x[1]) + sq(x[1] - x[2]) + sq(sq(x[2] - x[3])) + sq(sq(x[3] - x[4]));
                y[1] = x[0] + x[1] * x[1] + x[2] * x[2] * x[2] - 2.0 - 3.0 * s2;
                y[2] = x[1] - x[2] * x[2] + x[3] + 2.0 - 2.0 * s2;
                y[3] = x[0] * x[4] - 2.0;
            }
            100 => {
                y[0] = sq(x[0] - 10.0)
                    + sq(x[1] - 12.0) * 5.0
                    + sq(sq(x[2]))
                    + sq(x[3] - 11.0) * 3.0
                    + sq(x[4]).powi(3) * 10.0
                    + x[5] * x[5] * 7.0
                    + sq(sq(x[6]))
                    - x[5] * x[6] * 4.0
                    - x[5] * 10.0
                    - x[6] * 8.0;
                y[1] = -(x[0] * x[0]) * 2.0 - sq(sq(x[1])) * 3.0 - x[2] - x[3] * x[3] * 4.0 - x[4] * 5.0 + 127.0;
                y[2] = -x[0] * 7.0 - x[1] * 3.0 - x[2] * x[2] * 10.0 - x[3] + x[4] + 282.0;
                y[3] = -x[0] * 23.0 - x[1] * x[1] - x[5] * x[5] * 6.0 + x[6] * 8.0 + 196.0;
                y[4] = -(x[0] * x[0]) * 4.0 - x[1] * x[1] + x[0] * x[1] * 3.0 - x[2] * x[2] * 2.0 - x[5] * 5.0
                    + x[6] * 11.0;
            }
            106 => {
                y[0] = x[0] + x[1] + x[2];
                y[1] = -(x[3] + x[5]) * 0.0025 + 1.0;
                y[2] = -(x[4] + x[6] - x[3]) * 0.0025 + 1.0;
                y[3] = -(x[7] - x[4]) * 0.01 + 1.0;
                y[4] = x[0] * x[5] - x[3] * 833.33252 - x[0] * 100.0 + 83333.333;
                y[5] = x[1] * x[6] - x[4] * 1250.0 - x[1] * x[3] + x[3] * 1250.0;
                y[6] = x[2] * x[7] - 1250000.0 - x[2] * x[4] + x[4] * 2500.0;
            }
            108 => {
                y[0] = (x[0] * x[3] - x[1] * x[2] + x[2] * x[8] - x[4] * x[8] + x[4] * x[7] - x[5] * x[6]) * -0.5;
                let one = c::<D>(1.0);
                y[1] = one - x[2] * x[2] - x[3] * x[3];
                y[2] = one - x[8] * x[8];
                y[3] = one - x[4] * x[4] - x[5] * x[5];
                y[4] = one - x[0] * x[0] - sq(x[1] - x[8]);
                y[5] = one - sq(x[0] - x[4]) - sq(x[1] - x[5]);
                y[6] = one - sq(x[0] - x[6]) - sq(x[1] - x[7]);
                y[7] = one - sq(x[2] - x[4]) - sq(x[3] - x[5]);
                y[8] = one - sq(x[2] - x[6]) - sq(x[3] - x[7]);
                y[9] = one - x[6] * x[6] - sq(x[7] - x[8]);
                y[10] = x[0] * x[3] - x[1] * x[2];
                y[11] = x[2] * x[8];
                y[12] = -(x[4] * x[8]);
                y[13] = x[4] * x[7] - x[5] * x[6];
            }
            111 | 112 => {
                let cc = [-6.089, -17.164, -34.054, -5.914, -24.721, -14.986, -24.1, -10.708, -26.662, -22.179];
                // HS111 in exponential variables, HS112 in the concentrations themselves
                let e: Vec<D> = if self.0 == 111 { x.iter().map(|v| v.exp()).collect() } else { x.to_vec() };
                let total = e.iter().fold(c::<D>(0.0), |a, &v| a + v);
                let lt = total.ln();
                y[0] = (0..10).fold(c::<D>(0.0), |a, j| {
                    let logx = if self.0 == 111 { x[j] } else { x[j].ln() };
                    a + e[j] * (logx - lt + cc[j])
                });
                y[1] = e[0] + e[1] * 2.0 + e[2] * 2.0 + e[5] + e[9] - 2.0;
                y[2] = e[3] + e[4] * 2.0 + e[5] + e[6] - 1.0;
                y[3] = e[2] + e[6] + e[7] + e[8] * 2.0 + e[9] - 1.0;
            }
            113 => {
                y[0] = x[0] * x[0] + x[1] * x[1] + x[0] * x[1] - x[0] * 14.0 - x[1] * 16.0
                    + sq(x[2] - 10.0)
                    + sq(x[3] - 5.0) * 4.0
                    + sq(x[4] - 3.0)
                    + sq(x[5] - 1.0) * 2.0
                    + x[6] * x[6] * 5.0
                    + sq(x[7] - 11.0) * 7.0
                    + sq(x[8] - 10.0) * 2.0
                    + sq(x[9] - 7.0)
                    + 45.0;
                y[1] = -x[0] * 4.0 - x[1] * 5.0 + x[6] * 3.0 - x[7] * 9.0 + 105.0;
                y[2] = -x[0] * 10.0 + x[1] * 8.0 + x[6] * 17.0 - x[7] * 2.0;
                y[3] = x[0] * 8.0 - x[1] * 2.0 - x[8] * 5.0 + x[9] * 2.0 + 12.0;
                y[4] = -sq(x[0] - 2.0) * 3.0 - sq(x[1] - 3.0) * 4.0 - x[2] * x[2] * 2.0 + x[3] * 7.0 + 120.0;
                y[5] = -(x[0] * x[0]) * 5.0 - x[1] * 8.0 - sq(x[2] - 6.0) + x[3] * 2.0 + 40.0;
                y[6] = -sq(x[0] - 8.0) * 0.5 - sq(x[1] - 4.0) * 2.0 - x[4] * x[4] * 3.0 + x[5] + 30.0;
                y[7] = -(x[0] * x[0]) - sq(x[1] - 2.0) * 2.0 + x[0] * x[1] * 2.0 - x[4] * 14.0 + x[5] * 6.0;
                y[8] = x[0] * 3.0 - x[1] * 6.0 - sq(x[8] - 8.0) * 12.0 + x[9] * 7.0;
            }
            116 => {
                let (a, b, cc, d, e, f) = (0.002, 1.262626, 1.231059, 0.03475, 0.975, 0.00975);
                y[0] = x[10] + x[11] + x[12];
                y[1] = x[2] - x[1];
                y[2] = x[1] - x[0];
                y[3] = -x[6] * a + x[7] * a + 1.0;
                y[4] = x[10] + x[11] + x[12] - 50.0;
                y[5] = x[12] - x[9] * b + x[2] * x[9] * cc;
                y[6] = x[4] - x[1] * d - x[1] * x[4] * e + x[1] * x[1] * f;
                y[7] = x[5] - x[2] * d - x[2] * x[5] * e + x[2] * x[2] * f;
                y[8] = x[3] - x[0] * d - x[0] * x[3] * e + x[0] * x[0] * f;
                y[9] = x[11] - x[8] * b + x[1] * x[8] * cc;
                y[10] = x[10] - x[7] * b + x[0] * x[7] * cc;
                y[11] = x[4] * x[6] - x[0] * x[7] - x[3] * x[6] + x[3] * x[7];
                y[12] = -(x[1] * x[8] + x[4] * x[7] - x[0] * x[7] - x[5] * x[8]) * a - x[4] - x[5] + 1.0;
                y[13] = x[1] * x[8] - x[2] * x[9] - x[5] * x[8] - x[1] * 500.0 + x[5] * 500.0 + x[1] * x[9];
                y[14] = x[1] - 0.9 - (x[1] * x[9] - x[2] * x[9]) * a;
                y[15] = -(x[10] + x[11] + x[12]) + 250.0;
            }
            118 => {
                y[0] = (0..5).fold(c::<D>(0.0), |s, k| {
                    let (a, b, cc) = (x[3 * k], x[3 * k + 1], x[3 * k + 2]);
                    s + a * 2.3 + a * a * 0.0001 + b * 1.7 + b * b * 0.0001 + cc * 2.2 + cc * cc * 0.00015
                });
                for j in 0..4 {
                    y[1 + 3 * j] = x[3 * j + 3] - x[3 * j] + 7.0;
                    y[2 + 3 * j] = x[3 * j + 4] - x[3 * j + 1] + 7.0;
                    y[3 + 3 * j] = x[3 * j + 5] - x[3 * j + 2] + 7.0;
                }
                let demand = [60.0, 50.0, 70.0, 85.0, 100.0];
                for k in 0..5 {
                    y[13 + k] = x[3 * k] + x[3 * k + 1] + x[3 * k + 2] - demand[k];
                }
            }
            _ => unreachable!(),
        }
    }
}

#[test]
fn hock_schittkowski_bank() {
    let mut rows = Vec::new();
    let mut failures = Vec::new();
    let mut iters = Vec::new();
    for p in PROBLEMS {
        let (n, _, _, gb, fstar, source) = spec(p);
        let (nlp, x0) = nlp_for(p);
        let mut sqp = Sqp::new(edited(SqpSettings::default(), |s| {
            s.termination.max_iter = 1000;
        }));
        let r = sqp.solve(&nlp, &x0, &mut NoObserver);
        let err = (r.objective - fstar).abs() / fstar.abs().max(1.0);
        let ok = r.status.is_converged() && err <= 1e-6;
        rows.push(format!(
            "HS{p:<4} {n:>3} {:>3} {:<16} {:>18.10e} {:>18.10e} {:>9.1e} {:>5} {:>5} {:>6} {:>8.1}  {source}",
            gb.len(),
            r.status.as_str(),
            r.objective,
            fstar,
            err,
            r.stats.iterations,
            r.stats.qp_solves,
            r.stats.qp_iterations,
            r.stats.time_total * 1e3
        ));
        iters.push(r.stats.iterations);
        if !ok {
            failures.push(format!(
                "HS{p}: status {:?}, objective {:.12e} vs {fstar:.12e} (rel {err:.1e})",
                r.status, r.objective
            ));
        }
    }
    println!("problem   n   m status                    objective          published  rel.err  iter   QPs  QPits  time[ms]  optimum from");
    for r in &rows {
        println!("{r}");
    }
    iters.sort_unstable();
    println!(
        "solved {}/{}; median iterations {}",
        PROBLEMS.len() - failures.len(),
        PROBLEMS.len(),
        iters[iters.len() / 2]
    );
    assert!(failures.is_empty(), "{} of {} problems failed:\n{}", failures.len(), PROBLEMS.len(), failures.join("\n"));
}

#[test]
fn warm_start_from_a_solution_finishes_at_once() {
    let (nlp, x0) = nlp_for(71);
    let cold = Sqp::new(SqpSettings::default()).solve(&nlp, &x0, &mut NoObserver);
    assert!(cold.status.is_converged());
    let warm = Sqp::new(SqpSettings::default()).solve_warm(&nlp, &cold.x, Some(&cold.lambda), &mut NoObserver);
    assert!(warm.status.is_converged(), "{:?}", warm.status);
    assert!(
        warm.stats.iterations <= 1,
        "warm start took {} iterations (cold {})",
        warm.stats.iterations,
        cold.stats.iterations
    );
    assert!((warm.objective - cold.objective).abs() < 1e-9);
}

/// Solve every bank problem with `settings`, assert each converges to its optimum
/// (relative error ≤ 1e-6), and return the statistics in bank order.
fn solve_bank_to_optimum(settings: &SqpSettings) -> Vec<solvers::SqpStats> {
    PROBLEMS
        .iter()
        .map(|&p| {
            let (_, _, _, _, fstar, _) = spec(p);
            let (nlp, x0) = nlp_for(p);
            let r = Sqp::new(settings.clone()).solve(&nlp, &x0, &mut NoObserver);
            let err = (r.objective - fstar).abs() / fstar.abs().max(1.0);
            assert!(r.status.is_converged() && err <= 1e-6, "HS{p}: {:?}, rel. error {err:.1e}", r.status);
            r.stats
        })
        .collect()
}

/// Repeated second-order corrections of QP steps (an option, off by default) solve the
/// whole bank, and the second correction is actually tried on some problem. Without Newton
/// steps, so that the QP steps the corrections belong to are the ones the bank takes
/// (with them, whether any QP step needs a second correction depends on how the Newton
/// steps go), and without the acceptable-level stop (HS106 ends there at a relative error
/// of 2e-9 without Newton steps).
#[test]
fn bank_with_two_second_order_corrections() {
    let base = edited(SqpSettings::default(), |s| {
        s.termination.max_iter = 1000;
        s.newton.enabled = false;
        s.termination.acceptable_iter = 0;
    });
    let one = solve_bank_to_optimum(&base);
    let two = solve_bank_to_optimum(&edited(base, |s| {
        s.acceptance.max_second_order_corrections = 2;
    }));
    let more_tries = one.iter().zip(&two).filter(|(a, b)| b.soc_tries > a.soc_tries).count();
    assert!(more_tries > 0, "no problem tried more corrections with 2 than with 1");
}

/// The bank without Newton steps still converges everywhere, and with them (the default)
/// Newton steps are taken and, on the problems where the QP steps converge slowly for lack
/// of curvature (HS78: x₁x₂x₃x₄x₅ on three equalities, an indefinite Hessian), they need
/// fewer iterations in total.
#[test]
fn newton_steps_are_taken_and_cut_iterations() {
    let (mut with_total, mut without_total, mut newton_steps) = (0, 0, 0);
    for p in PROBLEMS {
        let (_, _, _, _, fstar, _) = spec(p);
        let (nlp, x0) = nlp_for(p);
        // the iteration counts to full convergence: no stop at the acceptable level
        let on = Sqp::new(edited(SqpSettings::default(), |s| {
            s.termination.max_iter = 1000;
            s.termination.acceptable_iter = 0;
        }))
        .solve(&nlp, &x0, &mut NoObserver);
        let settings = edited(SqpSettings::default(), |s| {
            s.termination.max_iter = 1000;
            s.newton.enabled = false;
            s.termination.acceptable_iter = 0;
        });
        let off = Sqp::new(settings).solve(&nlp, &x0, &mut NoObserver);
        let err = (off.objective - fstar).abs() / fstar.abs().max(1.0);
        assert!(off.status.is_converged() && err <= 1e-6, "HS{p} without Newton steps: {:?}", off.status);
        with_total += on.stats.iterations;
        without_total += off.stats.iterations;
        newton_steps += on.stats.newton_steps;
        if p == 78 {
            assert!(on.stats.newton_steps > 0 && on.stats.factorisations > 0, "{:?}", on.stats);
            assert!(on.stats.iterations < off.stats.iterations, "{} vs {}", on.stats.iterations, off.stats.iterations);
        }
    }
    assert!(newton_steps > PROBLEMS.len(), "only {newton_steps} Newton steps in the bank");
    assert!(with_total < without_total, "{with_total} iterations with Newton steps, {without_total} without");
}

/// A Newton step starts from the active set the one before it settled on, so on HS106 the
/// Newton steps follow each other to the solution: 8 iterations. With the set estimated again from each new
/// point it took 44, a fallback QP step after every other Newton step.
#[test]
fn consecutive_newton_steps_keep_their_active_set() {
    let (_, _, _, _, fstar, _) = spec(106);
    let (nlp, x0) = nlp_for(106);
    let r = Sqp::new(edited(SqpSettings::default(), |s| {
        s.termination.max_iter = 1000;
    }))
    .solve(&nlp, &x0, &mut NoObserver);
    let err = (r.objective - fstar).abs() / fstar;
    assert!(r.status.is_converged() && err <= 1e-6, "{:?}, objective {}", r.status, r.objective);
    assert!(r.stats.iterations <= 15 && r.stats.newton_fallbacks <= 5, "{:?}", r.stats);
}

/// HS106 without Newton steps converges linearly (the convexified Hessian has lost the
/// curvature): it stops at the acceptable level, earlier than at the tolerances, and
/// near the solution.
#[test]
fn a_slow_tail_stops_at_the_acceptable_level() {
    let (_, _, _, _, fstar, _) = spec(106);
    let (nlp, x0) = nlp_for(106);
    let full = edited(SqpSettings::default(), |s| {
        s.termination.max_iter = 1000;
        s.newton.enabled = false;
        s.termination.acceptable_iter = 0;
    });
    let full = Sqp::new(full).solve(&nlp, &x0, &mut NoObserver);
    let settings = edited(SqpSettings::default(), |s| {
        s.termination.max_iter = 1000;
        s.newton.enabled = false;
    });
    let r = Sqp::new(settings).solve(&nlp, &x0, &mut NoObserver);
    assert!(full.status.is_converged(), "{:?}", full.status);
    assert_eq!(r.status, SqpStatus::Acceptable);
    assert!(r.status.is_solved() && !r.status.is_converged());
    assert!(r.stats.iterations < full.stats.iterations, "{} vs {}", r.stats.iterations, full.stats.iterations);
    // (the reported violation is the caller's, unscaled; termination tests the scaled one)
    assert!(r.stats.dual_infeasibility <= 1e-4, "{:?}", r.stats);
    let err = (r.objective - fstar).abs() / fstar.abs();
    assert!(err <= 1e-6, "relative objective error {err:.1e}");
}

/// Backtracking along rejected QP steps (an option, off by default) solves the whole bank,
/// and some problem takes a step that way.
#[test]
fn bank_with_backtracking_along_rejected_steps() {
    let settings = edited(SqpSettings::default(), |s| {
        s.termination.max_iter = 1000;
        s.experimental.backtracking_trials = 6;
    });
    let backtracked: usize = solve_bank_to_optimum(&settings).iter().map(|s| s.backtracking_steps).sum();
    assert!(backtracked > 0, "no step of the bank was taken by backtracking");
}

/// Projected backtracking along rejected QP steps (the default) and none both solve the
/// bank to its optima, from the usual trust radius and without Newton steps (so that the
/// QP steps are the bank's own); with it, some rejected step is taken shortened and
/// projected instead of being solved again on a smaller trust region.
#[test]
fn bank_with_and_without_projected_backtracking() {
    let on = edited(SqpSettings::default(), |s| {
        s.termination.max_iter = 1000;
        s.newton.enabled = false;
        s.termination.acceptable_iter = 0;
    });
    assert!(on.acceptance.projected_backtracking_trials > 0, "projected backtracking is on by default");
    let off = edited(on.clone(), |s| {
        s.acceptance.projected_backtracking_trials = 0;
    });
    let with = solve_bank_to_optimum(&on);
    let without = solve_bank_to_optimum(&off);
    assert!(without.iter().all(|s| s.projected_backtracks == 0));
    let taken: usize = with.iter().map(|s| s.projected_backtracks).sum();
    assert!(taken > 0, "no rejected step of the bank was taken by projected backtracking");
}

/// Second-order corrections left out after three failures in a row and tried every time
/// (the default) both solve the bank to its optima with the default settings; with the
/// rule some correction is left out, without it none, and every accepted correction was
/// tried. (Without Newton steps, k = 3
/// takes HS116 to another point, relative error 3.6e-5.)
#[test]
fn bank_with_and_without_skipping_failing_corrections() {
    let off = edited(SqpSettings::default(), |s| {
        s.termination.max_iter = 1000;
    });
    assert_eq!(off.experimental.soc_skip_after_failures, 0, "every correction is tried by default");
    let on = edited(off.clone(), |s| {
        s.experimental.soc_skip_after_failures = 3;
    });
    let with = solve_bank_to_optimum(&on);
    let without = solve_bank_to_optimum(&off);
    assert!(without.iter().all(|s| s.soc_skipped == 0));
    assert!(with.iter().chain(&without).all(|s| s.soc_accepted <= s.soc_tries));
    assert!(without.iter().map(|s| s.soc_accepted).sum::<usize>() > 0, "the bank takes corrected steps");
    assert!(with.iter().map(|s| s.soc_skipped).sum::<usize>() > 0, "with k = 3 no correction of the bank is left out");
}

/// The bank converges to its optima with and without the tight QPs, and with them most
/// QPs are solved without their elastic slacks.
#[test]
fn tight_qps_reach_the_same_optima_and_replace_most_elastic_qps() {
    let base = edited(SqpSettings::default(), |s| {
        s.termination.max_iter = 1000;
        s.newton.enabled = false;
        s.termination.acceptable_iter = 0;
    });
    let elastic = solve_bank_to_optimum(&base);
    let tight = solve_bank_to_optimum(&edited(base, |s| {
        s.experimental.tight_qps = true;
    }));
    assert!(elastic.iter().all(|s| s.qp_tight == 0 && s.qp_tight_failed == 0));
    let (solved, qps): (usize, usize) = tight.iter().fold((0, 0), |(a, b), s| (a + s.qp_tight, b + s.qp_solves));
    assert!(2 * solved > qps, "{solved} of {qps} QPs solved tight");
    assert!(tight.iter().all(|s| s.qp_tight + s.qp_tight_failed <= s.qp_solves));
}

/// Leaving out the feasibility LPs whose outcome a bound already settles changes nothing
/// but the work: the bank's iterates are the same to the last bit with every LP solved,
/// from the usual trust radius and from a small one (1e-3), where the radius limits how
/// far a step can reduce the violation and steering asks for LPs; some are left out.
#[test]
fn decided_feasibility_lps_are_left_out_without_changing_an_iterate() {
    let every = edited(SqpSettings::default(), |s| {
        s.termination.max_iter = 1000;
        s.penalty.skip_decided_feasibility_lps = false;
    });
    let some = edited(every.clone(), |s| {
        s.penalty.skip_decided_feasibility_lps = true;
    });
    let (mut skipped, mut solved) = (0, 0);
    for (p, small_radius) in PROBLEMS.iter().flat_map(|&p| [(p, false), (p, true)]) {
        let (nlp, x0) = nlp_for(p);
        let radius = if small_radius { 1e-3 } else { every.trust_region.initial_radius };
        let a = Sqp::new(edited(every.clone(), |s| {
            s.trust_region.initial_radius = radius;
        }))
        .solve(&nlp, &x0, &mut NoObserver);
        let b = Sqp::new(edited(some.clone(), |s| {
            s.trust_region.initial_radius = radius;
        }))
        .solve(&nlp, &x0, &mut NoObserver);
        assert_eq!(a.status, b.status, "HS{p}");
        assert_eq!(a.stats.iterations, b.stats.iterations, "HS{p}");
        assert_eq!(a.x, b.x, "HS{p}: the iterates differ");
        assert_eq!(a.stats.feasibility_lps_skipped, 0, "HS{p}");
        assert_eq!(a.stats.feasibility_lps, b.stats.feasibility_lps + b.stats.feasibility_lps_skipped, "HS{p}");
        assert_eq!(a.stats.qp_solves, b.stats.qp_solves + b.stats.feasibility_lps_skipped, "HS{p}");
        (skipped, solved) = (skipped + b.stats.feasibility_lps_skipped, solved + b.stats.feasibility_lps);
    }
    assert!(skipped > 0, "no feasibility LP of the bank was left out ({solved} solved)");
}
