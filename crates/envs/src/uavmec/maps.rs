//! The three maps (uavmec.md §9.1): area, fleet, users' layout and mobility, channel class,
//! occlusion and radii.

use super::channel::ChannelClass;

/// Side of every map's square area, metres.
pub const AREA: f64 = 1000.0;

/// One of the three maps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MapId {
    /// Medium: 4 UAVs, 20 users spread over the area, urban channel.
    Urban,
    /// Disaster relief: 3 UAVs from a corner pad, 20 nearly static users in 3 hotspots plus 2
    /// stragglers, bursty LS arrivals, heavy occlusion.
    Emergency,
    /// Large: 6 UAVs, 50 users (60 % in 4 clusters), dense-urban channel, short radii.
    Dense,
}

/// Where the users start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum UserLayout {
    /// Uniform over the area.
    Uniform,
    /// `clustered` users split evenly over `count` discs of `radius` metres whose centres lie
    /// in the central 80 % of the area, the rest uniform.
    Hotspots {
        /// Number of hotspots.
        count: usize,
        /// Radius of each, metres.
        radius: f64,
        /// Users inside hotspots.
        clustered: usize,
    },
}

/// Where the UAVs start.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Start {
    /// Uniform in the central 80 % of the area.
    Central,
    /// In a row on a take-off pad at the south-west corner.
    Pad,
}

/// A map's fixed description.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapSpec {
    /// UAVs (agents).
    pub n_uavs: usize,
    /// Ground users.
    pub n_users: usize,
    /// Al-Hourani class of the area.
    pub channel: ChannelClass,
    /// Flight altitude, metres.
    pub altitude: f64,
    /// Probability that a user on an NLoS link is hidden from a UAV (q_occ).
    pub occlusion: f64,
    /// Users' Gauss–Markov mean speed, m/s.
    pub mean_speed: f64,
    /// Users' speed noise std, m/s.
    pub speed_std: f64,
    /// Where users start.
    pub layout: UserLayout,
    /// Sensing radius r_s, metres: users beyond it are not observed.
    pub sensing_radius: f64,
    /// Service radius r_svc, metres: users beyond it cannot be admitted.
    pub service_radius: f64,
    /// Where the UAVs start.
    pub start: Start,
    /// Whether LS arrivals come in Markov-modulated bursts.
    pub bursts: bool,
}

impl MapId {
    /// Every map.
    pub const ALL: [MapId; 3] = [MapId::Urban, MapId::Emergency, MapId::Dense];

    /// Registry name.
    pub fn name(self) -> &'static str {
        match self {
            MapId::Urban => "urban",
            MapId::Emergency => "emergency",
            MapId::Dense => "dense",
        }
    }

    /// The map's description.
    pub fn spec(self) -> MapSpec {
        match self {
            MapId::Urban => MapSpec {
                n_uavs: 4,
                n_users: 20,
                channel: ChannelClass::URBAN,
                altitude: 100.0,
                occlusion: 0.3,
                mean_speed: 1.5,
                speed_std: 1.0,
                layout: UserLayout::Uniform,
                sensing_radius: 300.0,
                service_radius: 300.0,
                start: Start::Central,
                bursts: false,
            },
            MapId::Emergency => MapSpec {
                n_uavs: 3,
                n_users: 20,
                channel: ChannelClass::URBAN,
                altitude: 100.0,
                occlusion: 0.5,
                mean_speed: 0.2,
                speed_std: 0.1,
                layout: UserLayout::Hotspots { count: 3, radius: 60.0, clustered: 18 },
                sensing_radius: 300.0,
                service_radius: 300.0,
                start: Start::Pad,
                bursts: true,
            },
            MapId::Dense => MapSpec {
                n_uavs: 6,
                n_users: 50,
                channel: ChannelClass::DENSE_URBAN,
                altitude: 100.0,
                occlusion: 0.4,
                mean_speed: 1.0,
                speed_std: 1.0,
                layout: UserLayout::Hotspots { count: 4, radius: 100.0, clustered: 30 },
                sensing_radius: 200.0,
                service_radius: 250.0,
                start: Start::Central,
                bursts: false,
            },
        }
    }
}
