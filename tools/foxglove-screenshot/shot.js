// Screenshots the 3D panel of Foxglove Studio (studio-base 1.48.0, served by shoot.sh) showing a
// session at a moment: node shot.js URL OUT.png. Chromium headless, WebGL in software.
const { chromium } = require("playwright-core");

const [url, out] = process.argv.slice(2);
const wait = Number(process.env.WAIT || 25);

(async () => {
  const browser = await chromium.launch({
    executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
    headless: true,
    args: ["--no-sandbox", "--use-gl=angle", "--use-angle=swiftshader",
           "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist"],
  });
  const page = await browser.newPage({ viewport: { width: 1600, height: 1000 } });
  page.on("pageerror", (e) => console.log("[pageerror]", String(e).slice(0, 400)));
  await page.goto(url, { waitUntil: "load", timeout: 120000 });
  // The app loads the file, seeks and draws; there is no "done" signal to wait for.
  await page.waitForTimeout(wait * 1000);
  const error = await page.evaluate(() => window.__engramHostError);
  if (error) throw new Error("the host page failed: " + error);
  // Dismiss the "Open settings to configure topics and layers" hint, if shown.
  const hint = page.getByText("Open settings to configure topics and layers");
  if (await hint.count()) {
    const close = hint.locator("xpath=..").locator("button");
    if (await close.count()) await close.first().click().catch(() => {});
  }
  // Collapse the left "Data source" sidebar (its icon in the left bar).
  await page.mouse.click(25, 25);
  await page.waitForTimeout(2000);
  await page.screenshot({ path: out.replace(/\.png$/, "-full.png") });
  // The innermost tile titled "3D" with one canvas is the 3D panel.
  const found = await page.evaluate(() => {
    const t = [...document.querySelectorAll(".mosaic-tile")].find((el) =>
      el.innerText.startsWith("3D") && el.querySelectorAll("canvas").length === 1 &&
      !el.querySelector(".mosaic-tile"));
    if (t) t.id = "engram-3d-tile";
    return !!t;
  });
  if (!found) throw new Error("no 3D panel on the page (see " + out.replace(/\.png$/, "-full.png") + ")");
  await page.locator("#engram-3d-tile").screenshot({ path: out });
  console.log("wrote", out);
  await browser.close();
})().catch((e) => { console.error(e); process.exit(1); });
