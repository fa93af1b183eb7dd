//! `[system]`: which dynamics a world controls, with its parameters. The arm's `m` and `l` must be
//! given; the DC-DC converter's default to the SCOTS benchmark ([`DcDc::BENCHMARK`]); the vehicle
//! has none.

use super::System;
use super::context::Ctx;
use super::schema::{RawSystem, SystemKind};
use crate::error::Result;
use crate::model::{Arm, DcDc, Vehicle};

/// Validates `[system]`; a parameter of another kind is an error, not silently ignored.
pub(super) fn system(ctx: &Ctx<'_>, raw: &RawSystem) -> Result<System> {
    let arm_keys = [("m", raw.m.is_some()), ("l", raw.l.is_some())];
    let dcdc_keys = [
        ("xc", raw.xc.is_some()),
        ("xl", raw.xl.is_some()),
        ("rc", raw.rc.is_some()),
        ("rl", raw.rl.is_some()),
        ("ro", raw.ro.is_some()),
        ("vs", raw.vs.is_some()),
    ];
    match raw.kind {
        SystemKind::Vehicle => {
            ctx.only_of_kind("system", "vehicle", &arm_keys)?;
            ctx.only_of_kind("system", "vehicle", &dcdc_keys)?;
            Ok(System::Vehicle(Vehicle))
        }
        SystemKind::Dcdc => {
            ctx.only_of_kind("system", "dcdc", &arm_keys)?;
            dcdc(ctx, raw).map(System::DcDc)
        }
        SystemKind::Arm => {
            ctx.only_of_kind("system", "arm", &dcdc_keys)?;
            arm(ctx, raw).map(System::Arm)
        }
    }
}

fn arm(ctx: &Ctx<'_>, raw: &RawSystem) -> Result<Arm> {
    let m = raw
        .m
        .ok_or_else(|| ctx.err("system.m", "required for kind = \"arm\" (gravity coefficient, 1/s^2)"))?;
    let l =
        raw.l.ok_or_else(|| ctx.err("system.l", "required for kind = \"arm\" (damping coefficient, 1/s)"))?;
    // Presence of both before the range of either: the order in which errors are reported. Either
    // sign: m < 0 is the inverted arm (x1 from the upright), l < 0 negative damping.
    let m = ctx.finite("system.m", m)?;
    let l = ctx.finite("system.l", l)?;
    Ok(Arm { m, l })
}

fn dcdc(ctx: &Ctx<'_>, raw: &RawSystem) -> Result<DcDc> {
    let d = DcDc::BENCHMARK;
    let positive = |key: &str, value: Option<f64>, default: f64| {
        ctx.positive(&format!("system.{key}"), value.unwrap_or(default))
    };
    Ok(DcDc {
        xc: positive("xc", raw.xc, d.xc)?,
        xl: positive("xl", raw.xl, d.xl)?,
        rc: positive("rc", raw.rc, d.rc)?,
        rl: positive("rl", raw.rl, d.rl)?,
        ro: positive("ro", raw.ro, d.ro)?,
        vs: positive("vs", raw.vs, d.vs)?,
    })
}
