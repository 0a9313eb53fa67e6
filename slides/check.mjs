// check.mjs: opens every built deck in headless Chromium (puppeteer-core driving the
// system's browser, nothing downloaded), goes through every slide, and fails when
//   - Chromium cannot start or a deck does not load,
//   - a deck has no slides, or a slide shows neither text nor a picture,
//   - a picture does not load,
//   - anything on a slide reaches past the slide's content box (code that overflows).
// It writes a PNG screenshot of the first SHOTS slides of each deck (0: every slide).
//
// usage: node slides/check.mjs --out DIR [--shots N] [--chromium PATH] DECK.html...
import { mkdirSync } from 'node:fs';
import { basename, join, resolve } from 'node:path';
import { pathToFileURL } from 'node:url';
import puppeteer from 'puppeteer-core';

const args = process.argv.slice(2);
let out = null;
let shots = 3;
let chromium = process.env.CHROMIUM || '/usr/bin/chromium';
const decks = [];
for (let i = 0; i < args.length; i++) {
  if (args[i] === '--out') out = args[++i];
  else if (args[i] === '--shots') shots = Number(args[++i]);
  else if (args[i] === '--chromium') chromium = args[++i];
  else decks.push(args[i]);
}
if (!out || decks.length === 0 || !Number.isInteger(shots) || shots < 0) {
  console.error('usage: node slides/check.mjs --out DIR [--shots N] [--chromium PATH] DECK...');
  process.exit(2);
}
mkdirSync(out, { recursive: true });

// Runs in the page: what is wrong with the slide shown now (an empty list when nothing).
function inspectSlide(index) {
  const svgs = [...document.querySelectorAll('svg[data-marpit-svg]')];
  const section = svgs[index].querySelector('section');
  const problems = [];
  const box = section.getBoundingClientRect();
  const scale = box.width / section.offsetWidth;
  const style = getComputedStyle(section);
  const limit = {
    right: box.right - parseFloat(style.paddingRight) * scale + 2,
    bottom: box.bottom - parseFloat(style.paddingBottom) * scale + 2,
  };
  const text = section.innerText.trim();
  const images = [...section.querySelectorAll('img')];
  if (!text && images.length === 0) problems.push('the slide is empty');
  for (const img of images) {
    if (!img.complete || img.naturalWidth === 0) problems.push(`picture not loaded: ${img.src}`);
  }
  for (const el of section.querySelectorAll('*')) {
    if (el.closest('header, footer')) continue;
    const r = el.getBoundingClientRect();
    if (r.width === 0 && r.height === 0) continue;
    const what = `<${el.tagName.toLowerCase()}> "${(el.innerText || el.alt || '')
      .trim().split('\n')[0].slice(0, 60)}"`;
    const below = Math.round((r.bottom - limit.bottom) / scale);
    const right = Math.round((r.right - limit.right) / scale);
    if (below > 0) {
      problems.push(`${what} ends ${below} px below the content box`);
      break;
    }
    if (right > 0) {
      problems.push(`${what} ends ${right} px right of the content box`);
      break;
    }
  }
  return { problems, title: (section.querySelector('h1, h2') || {}).innerText || '' };
}

let failures = 0;
let browser;
try {
  browser = await puppeteer.launch({
    executablePath: chromium,
    headless: true,
    args: ['--no-sandbox', '--disable-gpu', '--disable-dev-shm-usage', '--hide-scrollbars',
      '--no-first-run', '--mute-audio'],
  });
} catch (error) {
  console.error(`slides-check: Chromium (${chromium}) did not start: ${error.message}`);
  process.exit(1);
}
try {
  for (const deck of decks) {
    const page = await browser.newPage();
    await page.setViewport({ width: 1280, height: 720 });
    const errors = [];
    page.on('pageerror', (e) => errors.push(e.message));
    const url = pathToFileURL(resolve(deck)).href;
    const response = await page.goto(url, { waitUntil: 'load' });
    if (!response || !response.ok()) {
      console.error(`slides-check: ${deck}: did not load`);
      failures++;
      continue;
    }
    // the on-screen controls of Marp's viewer would cover part of every screenshot
    await page.addStyleTag({ content: '.bespoke-marp-osc { display: none !important; }' });
    const count = await page.evaluate(
      () => document.querySelectorAll('svg[data-marpit-svg] section').length);
    if (count === 0) {
      console.error(`slides-check: ${deck}: the page has no slides`);
      failures++;
      continue;
    }
    const name = basename(deck, '.html');
    const taken = [];
    for (let i = 0; i < count; i++) {
      await page.evaluate((n) => { window.location.hash = `#${n}`; }, i + 1);
      await page.waitForFunction(
        (n) => document.querySelectorAll('svg[data-marpit-svg]')[n]
          .classList.contains('bespoke-marp-active'), { timeout: 5000 }, i);
      await page.evaluate(() => new Promise((r) => requestAnimationFrame(() => r())));
      const { problems, title } = await page.evaluate(inspectSlide, i);
      for (const p of problems) {
        console.error(`slides-check: ${deck}, slide ${i + 1} (${title}): ${p}`);
        failures++;
      }
      if (shots === 0 || i < shots) {
        const file = join(out, `${name}-${String(i + 1).padStart(2, '0')}.png`);
        await page.screenshot({ path: file });
        taken.push(file);
      }
    }
    for (const e of errors) {
      console.error(`slides-check: ${deck}: script error: ${e}`);
      failures++;
    }
    console.log(`slides-check: ${deck}: ${count} slides, ${taken.length} screenshots`);
    await page.close();
  }
} finally {
  await browser.close();
}
if (failures) {
  console.error(`slides-check: ${failures} problem(s)`);
  process.exit(1);
}
