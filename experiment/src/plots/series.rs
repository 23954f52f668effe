//! The plots' decimated data, kept in memory as f32.
//!
//! A time series keeps, per bucket of consecutive samples, the bucket's smallest and largest
//! finite value (in time order), so that peaks and chattering survive the decimation. A path
//! (x-y and 3-D) keeps every k-th sample and the last. Non-finite values are dropped (the
//! metrics flag them).

/// A time series decimated by bucket min/max.
#[derive(Debug, Clone)]
pub struct Series {
    t: Vec<f32>,
    y: Vec<f32>,
    bucket: usize,
    n: usize,
    lo: Option<(f32, f32)>,
    hi: Option<(f32, f32)>,
}

impl Series {
    /// Buckets of `bucket` samples; room for `capacity` points without reallocating.
    pub fn new(bucket: usize, capacity: usize) -> Self {
        Self {
            t: Vec::with_capacity(capacity),
            y: Vec::with_capacity(capacity),
            bucket: bucket.max(1),
            n: 0,
            lo: None,
            hi: None,
        }
    }

    pub fn push(&mut self, t: f64, y: f64) {
        // Finite in f32 too: a diverging run's 1e100 would become an infinity.
        let p = (t as f32, y as f32);
        if p.0.is_finite() && p.1.is_finite() {
            if self.lo.is_none_or(|(_, v)| p.1 < v) {
                self.lo = Some(p);
            }
            if self.hi.is_none_or(|(_, v)| p.1 > v) {
                self.hi = Some(p);
            }
        }
        self.n += 1;
        if self.n >= self.bucket {
            self.flush();
        }
    }

    /// Closes the current bucket (at the end of the run).
    pub fn flush(&mut self) {
        let mut pts = [self.lo.take(), self.hi.take()];
        if let [Some(a), Some(b)] = pts {
            if a.0 > b.0 {
                pts = [Some(b), Some(a)];
            } else if a == b {
                pts[1] = None;
            }
        }
        for (t, y) in pts.into_iter().flatten() {
            self.t.push(t);
            self.y.push(y);
        }
        self.n = 0;
    }

    /// The kept points as (t, y).
    pub fn points(&self) -> impl Iterator<Item = (f64, f64)> + Clone + '_ {
        self.t
            .iter()
            .zip(&self.y)
            .map(|(&t, &y)| (f64::from(t), f64::from(y)))
    }

    #[cfg(test)]
    fn len(&self) -> usize {
        self.t.len()
    }
}

/// A path decimated by keeping every k-th sample (and the last).
#[derive(Debug, Clone)]
pub struct Path3 {
    p: Vec<[f32; 3]>,
    stride: usize,
    /// Samples to skip before the next kept one.
    skip: usize,
    last: Option<[f32; 3]>,
}

impl Path3 {
    /// Keeps every `stride`-th sample; room for `capacity` points without reallocating.
    pub fn new(stride: usize, capacity: usize) -> Self {
        Self {
            p: Vec::with_capacity(capacity),
            stride: stride.max(1),
            skip: 0,
            last: None,
        }
    }

    pub fn push(&mut self, x: f64, y: f64, z: f64) {
        let p = [x as f32, y as f32, z as f32];
        if !p.iter().all(|v| v.is_finite()) {
            return;
        }
        if self.skip == 0 {
            self.p.push(p);
            self.last = None;
            self.skip = self.stride - 1;
        } else {
            self.last = Some(p);
            self.skip -= 1;
        }
    }

    /// Keeps the last sample (at the end of the run).
    pub fn finish(&mut self) {
        if let Some(p) = self.last.take() {
            self.p.push(p);
        }
    }

    /// Number of kept points.
    pub fn len(&self) -> usize {
        self.p.len()
    }

    pub fn is_empty(&self) -> bool {
        self.p.is_empty()
    }

    /// The kept points as (x, y, z).
    pub fn xyz(&self) -> impl Iterator<Item = (f64, f64, f64)> + Clone + '_ {
        self.p
            .iter()
            .map(|p| (f64::from(p[0]), f64::from(p[1]), f64::from(p[2])))
    }
}

#[cfg(test)]
mod tests {
    use super::super::MAX_POINTS;
    use super::*;

    #[test]
    fn series_keeps_extremes_within_budget() {
        let steps: usize = 100_000;
        let bucket = steps.div_ceil(MAX_POINTS / 2);
        let mut s = Series::new(bucket, 2 * steps / bucket + 2);
        for i in 0..steps {
            let y = if i == 54_321 {
                10.0
            } else {
                (i as f64 * 0.01).sin()
            };
            s.push(i as f64, y);
        }
        s.flush();
        assert!(s.len() <= MAX_POINTS + 2, "{}", s.len());
        assert!(s.points().any(|(_, y)| y == 10.0));
        let ts: Vec<f64> = s.points().map(|p| p.0).collect();
        assert!(ts.windows(2).all(|w| w[0] <= w[1]));
    }

    #[test]
    fn path_keeps_first_and_last() {
        let mut p = Path3::new(7, 100);
        for i in 0..50 {
            p.push(i as f64, 0.0, 0.0);
        }
        p.push(f64::NAN, 0.0, 0.0);
        p.finish();
        let xs: Vec<f64> = p.xyz().map(|q| q.0).collect();
        assert_eq!(xs.first(), Some(&0.0));
        assert_eq!(xs.last(), Some(&49.0));
    }
}
