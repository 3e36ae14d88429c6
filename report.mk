# Rules for the HTML report's chart library (issue 6), included by the
# Makefile.  uPlot (MIT) is installed by npm from the pinned lock file in
# src/report/assets/ and embedded into a generated header, so the report
# page carries it inline and opens offline.

REPORT_ASSETS   := src/report/assets
UPLOT_DIST      := $(REPORT_ASSETS)/node_modules/uplot/dist
UPLOT_JS        := $(UPLOT_DIST)/uPlot.iife.min.js
UPLOT_CSS       := $(UPLOT_DIST)/uPlot.min.css
PAGE_JS         := $(REPORT_ASSETS)/report.js
REPORT_ASSET_H  := $(BUILD)/gen/td_report_assets.h

# One npm ci for both files: the CSS is made by the JS file's rule.
$(UPLOT_JS): $(REPORT_ASSETS)/package.json $(REPORT_ASSETS)/package-lock.json
	npm ci --prefix $(REPORT_ASSETS) --no-audit --no-fund --loglevel=error
	touch $(UPLOT_JS) $(UPLOT_CSS)
$(UPLOT_CSS): $(UPLOT_JS)

# The page's own script (src/report/assets/report.js) is embedded the same
# way, so that it is kept, read and linted as JavaScript, not C strings.
$(REPORT_ASSET_H): $(UPLOT_JS) $(UPLOT_CSS) $(PAGE_JS) src/report/embed.sh
	sh src/report/embed.sh $@ $(UPLOT_JS) $(UPLOT_CSS) $(PAGE_JS)

$(BUILD)/src/report/html.o: $(REPORT_ASSET_H)
$(BUILD)/src/report/html.o: CPPFLAGS += -I$(BUILD)/gen

# Headless-Chromium check of rendered reports (tests/test_report_browser.c
# runs it; CI needs the Debian packages chromium and chromium-driver).
.PHONY: browser-check
browser-check: $(BUILD)/tests/test_report_browser $(PROGRAMS)
	BIN=$(BIN) $(BUILD)/tests/test_report_browser
