// Hosts the built bundle of @foxglove/studio-base 1.48.0 (as studio-web did): in-memory app
// settings, an in-memory layout store holding layout.json as "engram", the data source named by
// the URL (?ds=remote-file&ds.url=…).
(async function () {
  const S = window; // UMD bundle puts its exports on self
  const h = React.createElement;

  class MemAppConfiguration {
    constructor(defaults) { this.values = new Map(Object.entries(defaults)); this.listeners = new Map(); }
    get(key) { return this.values.get(key); }
    async set(key, value) { this.values.set(key, value); (this.listeners.get(key) || []).forEach((cb) => cb(value)); }
    addChangeListener(key, cb) { if (!this.listeners.has(key)) this.listeners.set(key, []); this.listeners.get(key).push(cb); }
    removeChangeListener(key, cb) { const l = this.listeners.get(key) || []; const i = l.indexOf(cb); if (i >= 0) l.splice(i, 1); }
  }

  // Layout storage seeded with /layout.json under id "engram".
  const layoutData = await (await fetch("layout.json")).json();
  class MemLayoutStorage {
    constructor() { this.store = new Map(); }
    ns(n) { if (!this.store.has(n)) this.store.set(n, new Map()); return this.store.get(n); }
    seed(n) {
      const m = this.ns(n);
      if (!m.has("engram")) {
        m.set("engram", { id: "engram", name: "engram", permission: "CREATOR_WRITE",
          baseline: { data: layoutData, savedAt: new Date().toISOString() }, working: undefined, syncInfo: undefined });
      }
      return m;
    }
    async list(n) { return [...this.seed(n).values()]; }
    async get(n, id) { return this.seed(n).get(id); }
    async put(n, layout) { this.seed(n).set(layout.id, layout); return layout; }
    async delete(n, id) { this.seed(n).delete(id); }
    async importLayouts() {}
    async migrateUnnamespacedLayouts() {}
  }

  S.installDevtoolsFormatters && S.installDevtoolsFormatters();
  S.overwriteFetch && S.overwriteFetch();
  await S.waitForFonts();
  await S.initI18n();

  const appConfiguration = new MemAppConfiguration({
    [S.AppSetting.SHOW_OPEN_DIALOG_ON_STARTUP]: false,
    [S.AppSetting.TELEMETRY_ENABLED]: false,
    [S.AppSetting.CRASH_REPORTING_ENABLED]: false,
    [S.AppSetting.LAUNCH_PREFERENCE]: "web",
    [S.AppSetting.COLOR_SCHEME]: "dark",
    [S.AppSetting.HIDE_SIGN_IN_PROMPT]: true,
  });
  const dataSources = [
    new S.RemoteDataSourceFactory(),
    new S.McapLocalDataSourceFactory(),
    new S.FoxgloveWebSocketDataSourceFactory(),
  ];
  const app = h(S.App, {
    deepLinks: [window.location.href],
    dataSources,
    appConfiguration,
    layoutStorage: new MemLayoutStorage(),
    extensionLoaders: [],
    enableGlobalCss: true,
    enableLaunchPreferenceScreen: false,
  });
  ReactDOM.render(app, document.getElementById("root"));
  window.__engramHostRendered = true;
})().catch((e) => { console.error("host failed", e); window.__engramHostError = String(e && e.stack || e); });
