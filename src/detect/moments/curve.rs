pub struct Curve;
pub struct CurveSettings;
pub fn limit_curves() {}
